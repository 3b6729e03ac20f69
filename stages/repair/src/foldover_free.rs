//! The foldover-free map optimization of Garanzha, Kaporin, Kudryavtseva,
//! Protais, Ray and Sokolov 2021 ("Foldover-free maps in 50 lines of
//! code"), applied to the quantized polycube map as Sec. 8 of the paper
//! prescribes, to remove local inversions.
//!
//! Per tet, with J the Jacobian of the map relative to a reference tet and
//! D = det J, the energy is
//!   (1 - lambda) tr(J^T J) / chi(D, eps)^(2/3) + lambda (D^2 + 1) / chi(D, eps),
//! the first term measuring shape distortion, the second volume distortion,
//! with the regularized determinant chi(D, eps) = (D + sqrt(eps^2 + D^2)) / 2.
//! chi is positive for every D, so the energy is finite on inverted tets
//! and can pull them out; as eps falls it tends to a barrier at D = 0.
//! Each eps is minimized by L-BFGS ([`crate::lbfgs`]); then eps is chosen
//! so that chi at the smallest determinant shrinks by the relative energy
//! decrease just achieved, at least by a tenth (the paper's sequence), and
//! the run ends once no tet is inverted and the energy no longer decreases.
//!
//! Three choices differ from the paper's code, for speed on 50K-tet maps
//! and for the tets no map can repair: each eps gets a few L-BFGS
//! iterations (20 by default) instead of a full minimization, which
//! measured 2-4 times fewer iterations in total for the same result; once
//! no tet is inverted eps drops straight to its floor, so the exact barrier
//! lifts the smallest determinants instead of a large eps ignoring them;
//! and a run whose number of inverted tets stops falling ends as stalled
//! (tets the constraints lock inverted would otherwise run to the cap).
//!
//! The reference tets are the input tets (or regular tets of their volume),
//! scaled uniformly so they fill the parameter volume: det J is then the
//! tet's volume relative to the average, and J = identity is the ideal.

use nalgebra::Matrix3;
use rayon::prelude::*;

use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Chart, StageError};

use crate::boundary_orientation::FacetElements;
use crate::error::RepairError;
use crate::lbfgs::{LbfgsOptions, minimize};
use crate::reduced_map::ReducedMap;

/// The floor of the regularization parameter: the barrier is exact up to
/// determinants of this size (relative to the average tet).
pub const EPS_MIN: f64 = 1e-9;

/// The regularized determinant chi(D, eps) = (D + sqrt(eps^2 + D^2)) / 2,
/// in a form without cancellation for negative D.
#[inline]
pub fn chi(d: f64, eps: f64) -> f64 {
    let r = (eps * eps + d * d).sqrt();
    if d >= 0.0 {
        0.5 * (d + r)
    } else {
        0.5 * eps * eps / (r - d)
    }
}

/// d chi / d D = chi / sqrt(eps^2 + D^2).
#[inline]
pub fn chi_derivative(d: f64, eps: f64) -> f64 {
    chi(d, eps) / (eps * eps + d * d).sqrt()
}

/// The energy of one Jacobian and its gradient with respect to J.
#[inline]
pub fn tet_energy(j: &Matrix3<f64>, eps: f64, lambda: f64) -> (f64, Matrix3<f64>) {
    let (a, b, c) = (
        j.column(0).into_owned(),
        j.column(1).into_owned(),
        j.column(2).into_owned(),
    );
    // d det / d J, column by column.
    let cofactor = Matrix3::from_columns(&[b.cross(&c), c.cross(&a), a.cross(&b)]);
    let det = a.dot(&cofactor.column(0));
    let r = (eps * eps + det * det).sqrt();
    let x = if det >= 0.0 {
        0.5 * (det + r)
    } else {
        0.5 * eps * eps / (r - det)
    };
    // Two divisions (three when inverted) and one cube root per tet:
    // chi' / chi = 1 / r, and chi^-1, chi^(-2/3) both come from chi^(-1/3).
    let inv_x13 = 1.0 / x.cbrt();
    let inv_x23 = inv_x13 * inv_x13;
    let inv_x = inv_x23 * inv_x13;
    let inv_r = 1.0 / r;
    let shape = j.norm_squared() * inv_x23;
    let volume = (det * det + 1.0) * inv_x;
    let energy = (1.0 - lambda) * shape + lambda * volume;
    let d_shape = -(2.0 / 3.0) * shape * inv_r;
    let d_volume = 2.0 * det * inv_x - volume * inv_r;
    let gradient = j * (2.0 * (1.0 - lambda) * inv_x23)
        + cofactor * ((1.0 - lambda) * d_shape + lambda * d_volume);
    (energy, gradient)
}

/// Which tet the Jacobian is measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reference {
    /// The input tet itself: the map is ideal where it is a similarity.
    Input,
    /// A regular tet of the input tet's volume: the map is ideal where its
    /// tets are regular.
    Regular,
}

/// The energy over a chart: tets, references and weights.
#[derive(Debug, Clone)]
pub struct FoldoverFreeEnergy {
    tets: Vec<[usize; 4]>,
    /// Per tet, the inverse of the scaled reference edge matrix.
    inverse_reference: Vec<Matrix3<f64>>,
    /// Per tet, its share of the reference volume (the weights sum to 1).
    weight: Vec<f64>,
    lambda: f64,
    /// The edge length of a tet of average volume, in map units.
    length_scale: f64,
    /// The tets in the energy, ascending: all but the excluded ones.
    active: Vec<usize>,
    /// The uniform scale of the references (map volume over input volume,
    /// cube root).
    scale: f64,
    /// Virtual tets keeping boundary facets unfolded in their planes, in
    /// the energy and in [`Self::min_det`] like tets.
    facets: FacetElements,
}

fn edge_matrix(p: &[Vec3; 4]) -> Matrix3<f64> {
    Matrix3::from_columns(&[p[1] - p[0], p[2] - p[0], p[3] - p[0]])
}

impl FoldoverFreeEnergy {
    /// The energy of maps of `chart` (the cut-open `mesh`) with shape-volume
    /// weight `lambda`, its references scaled to the volume of `map`.
    pub fn new(
        mesh: &TetMesh,
        chart: &Chart,
        map: &[Vec3],
        lambda: f64,
        reference: Reference,
    ) -> Result<Self, RepairError> {
        if !(0.0..=1.0).contains(&lambda) {
            return Err(RepairError::Lambda(lambda));
        }
        let tets = chart.tet_vertices.clone();
        let mut parameter_volume = 0.0;
        for t in &tets {
            parameter_volume += edge_matrix(&t.map(|c| map[c])).determinant() / 6.0;
        }
        let input_volume = mesh.volume();
        if !(parameter_volume > 0.0) || !(input_volume > 0.0) {
            return Err(RepairError::NotOrientationPreserving(parameter_volume));
        }
        let scale = (parameter_volume / input_volume).cbrt();
        // Edge matrix of a regular tet of unit volume, positively oriented.
        let regular = {
            let s = 1.0 / 2f64.sqrt();
            let p = [
                Vec3::new(1.0, 0.0, -s),
                Vec3::new(-1.0, 0.0, -s),
                Vec3::new(0.0, 1.0, s),
                Vec3::new(0.0, -1.0, s),
            ];
            let m = edge_matrix(&p);
            m / (m.determinant() / 6.0).cbrt()
        };
        let mut inverse_reference = Vec::with_capacity(tets.len());
        let mut weight = Vec::with_capacity(tets.len());
        for t in 0..mesh.tet_count() {
            let m = edge_matrix(&mesh.tet_points(t));
            let volume = m.determinant() / 6.0;
            let m = match reference {
                Reference::Input => m,
                Reference::Regular => regular * volume.max(0.0).cbrt(),
            };
            let inverse = (m * scale)
                .try_inverse()
                .filter(|_| volume > 0.0)
                .ok_or(RepairError::DegenerateTet { tet: t, volume })?;
            inverse_reference.push(inverse);
            weight.push(volume / input_volume);
        }
        let length_scale = (parameter_volume / tets.len().max(1) as f64 * 6.0 * 2f64.sqrt()).cbrt();
        let active = (0..tets.len()).collect();
        Ok(FoldoverFreeEnergy {
            tets,
            inverse_reference,
            weight,
            lambda,
            length_scale,
            active,
            scale,
            facets: FacetElements::default(),
        })
    }

    /// Leaves `tets` out of the energy and of [`Self::min_det`]: tets the
    /// constraints force flat ([`crate::forced_degeneracy`]).
    pub fn exclude(&mut self, tets: &[usize]) {
        let mut keep = vec![true; self.tets.len()];
        for &t in tets {
            if let Some(k) = keep.get_mut(t) {
                *k = false;
            }
        }
        self.active.retain(|&t| keep[t]);
    }

    /// Puts excluded `tets` back into the energy.
    pub fn restore(&mut self, tets: &[usize]) {
        self.active
            .extend(tets.iter().copied().filter(|&t| t < self.tets.len()));
        self.active.sort_unstable();
        self.active.dedup();
    }

    /// The uniform scale of the references against the input mesh.
    pub fn reference_scale(&self) -> f64 {
        self.scale
    }

    /// Adds virtual tets over boundary facets ([`crate::boundary_orientation`]).
    pub fn add_boundary_facets(&mut self, facets: FacetElements) {
        self.facets = facets;
    }

    /// The virtual tets over boundary facets.
    pub fn boundary_facets(&self) -> &FacetElements {
        &self.facets
    }

    /// Number of tets in the energy.
    pub fn active_count(&self) -> usize {
        self.active.len()
    }

    /// Number of tets.
    pub fn tet_count(&self) -> usize {
        self.tets.len()
    }

    /// The edge length of a regular tet of average volume in the map.
    pub fn length_scale(&self) -> f64 {
        self.length_scale
    }

    /// The Jacobian of tet `t` under chart positions `x`.
    #[inline]
    pub fn jacobian(&self, t: usize, x: &[Vec3]) -> Matrix3<f64> {
        edge_matrix(&self.tets[t].map(|c| x[c])) * self.inverse_reference[t]
    }

    /// Per tet, det J: its volume relative to its reference.
    pub fn determinants(&self, x: &[Vec3]) -> Vec<f64> {
        (0..self.tets.len())
            .map(|t| self.jacobian(t, x).determinant())
            .collect()
    }

    /// The smallest det J and the number of tets with det J <= 0, over the
    /// tets in the energy and the boundary facets' virtual tets.
    pub fn min_det(&self, x: &[Vec3]) -> (f64, usize) {
        // A minimum and a count do not depend on the order they are taken
        // in, so the chunks' results combine exactly in any order.
        let (tet_min, tet_inverted) = self
            .active
            .par_chunks(CHUNK)
            .map(|chunk| {
                chunk.iter().fold((f64::INFINITY, 0usize), |(m, n), &t| {
                    let d = self.jacobian(t, x).determinant();
                    (m.min(d), n + usize::from(!(d > 0.0)))
                })
            })
            .reduce(|| (f64::INFINITY, 0), |a, b| (a.0.min(b.0), a.1 + b.1));
        let (facet_min, facet_inverted) = (0..self.facets.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|k| {
                let d = self.facets.jacobian(k, x).determinant();
                (d, usize::from(!(d > 0.0)))
            })
            .reduce(|| (f64::INFINITY, 0), |a, b| (a.0.min(b.0), a.1 + b.1));
        (tet_min.min(facet_min), tet_inverted + facet_inverted)
    }

    /// The energy at chart positions `x`.
    pub fn value(&self, x: &[Vec3], eps: f64) -> f64 {
        let facets = &self.facets;
        let mut terms = vec![0.0; self.active.len()];
        self.active
            .par_chunks(CHUNK)
            .zip(terms.par_chunks_mut(CHUNK))
            .for_each(|(tets, out)| {
                for (&t, e) in tets.iter().zip(out) {
                    *e = self.weight[t] * tet_energy(&self.jacobian(t, x), eps, self.lambda).0;
                }
            });
        // Summed in tet order, as the serial loop did: the same value for
        // every thread count.
        terms.iter().sum::<f64>()
            + (0..facets.len())
                .map(|k| facets.weight(k) * tet_energy(&facets.jacobian(k, x), eps, self.lambda).0)
                .sum::<f64>()
    }

    /// The energy at chart positions `x`, its gradient written to `gradient`
    /// (one entry per chart vertex).
    pub fn value_and_gradient(&self, x: &[Vec3], eps: f64, gradient: &mut [Vec3]) -> f64 {
        self.value_and_gradient_with(x, eps, gradient, &mut EnergyScratch::default())
    }

    /// [`Self::value_and_gradient`] reusing `scratch` between calls (the
    /// per-tet terms, 80 bytes a tet, are not allocated again).
    ///
    /// The per-tet terms, the costly part, are computed on all threads in
    /// chunks of fixed length; the sums into the energy and into each
    /// vertex's gradient then run on one thread in tet order, so the result
    /// is the serial loop's bit for bit, whatever the number of threads.
    pub fn value_and_gradient_with(
        &self,
        x: &[Vec3],
        eps: f64,
        gradient: &mut [Vec3],
        scratch: &mut EnergyScratch,
    ) -> f64 {
        let terms = &mut scratch.terms;
        terms.resize(self.active.len(), TetTerm::default());
        self.active
            .par_chunks(CHUNK)
            .zip(terms.par_chunks_mut(CHUNK))
            .for_each(|(tets, out)| {
                for (&t, term) in tets.iter().zip(out) {
                    *term = self.tet_term(t, x, eps);
                }
            });
        gradient.fill(Vec3::zeros());
        let mut total = 0.0;
        for (&t, term) in self.active.iter().zip(terms.iter()) {
            let tet = &self.tets[t];
            let [g1, g2, g3] = term.gradient;
            total += term.energy;
            gradient[tet[1]] += g1;
            gradient[tet[2]] += g2;
            gradient[tet[3]] += g3;
            gradient[tet[0]] -= g1 + g2 + g3;
        }
        let facets = &self.facets;
        let facet_terms = &mut scratch.facet_terms;
        facet_terms.resize(facets.len(), TetTerm::default());
        facet_terms
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(chunk, out)| {
                for (i, term) in out.iter_mut().enumerate() {
                    let k = chunk * CHUNK + i;
                    let (e, g) = tet_energy(&facets.jacobian(k, x), eps, self.lambda);
                    let w = facets.weight(k);
                    *term = TetTerm {
                        energy: w * e,
                        gradient: facets.gradient_shares(k, &(g * w)),
                    };
                }
            });
        for (k, term) in facet_terms.iter().enumerate() {
            let [a, b, c] = facets.corners(k);
            total += term.energy;
            gradient[a] += term.gradient[0];
            gradient[b] += term.gradient[1];
            gradient[c] += term.gradient[2];
        }
        total
    }

    /// Tet `t`'s weighted energy and its gradient with respect to its
    /// vertices 1, 2, 3 (vertex 0's is minus their sum).
    #[inline]
    fn tet_term(&self, t: usize, x: &[Vec3], eps: f64) -> TetTerm {
        let (e, g) = tet_energy(&self.jacobian(t, x), eps, self.lambda);
        // J = X M^-1, so dE/dX = dE/dJ M^-T; column k moves vertex k + 1.
        let gx = (g * self.weight[t]) * self.inverse_reference[t].transpose();
        TetTerm {
            energy: self.weight[t] * e,
            gradient: [
                gx.column(0).into_owned(),
                gx.column(1).into_owned(),
                gx.column(2).into_owned(),
            ],
        }
    }
}

/// Tets per parallel task: large enough that scheduling costs nothing
/// against the tets' work, small enough that both cores share the load.
/// Fixed, so the work is split the same way on every run.
const CHUNK: usize = 2048;

/// One tet's share of the energy and of three of its vertices' gradient.
#[derive(Debug, Clone, Copy, Default)]
struct TetTerm {
    energy: f64,
    gradient: [Vec3; 3],
}

/// Scratch space of [`FoldoverFreeEnergy::value_and_gradient_with`].
#[derive(Debug, Clone, Default)]
pub struct EnergyScratch {
    terms: Vec<TetTerm>,
    /// The boundary facets' virtual tets: energy and the gradient of their
    /// three corners.
    facet_terms: Vec<TetTerm>,
}

/// The first regularization parameter: large enough that the energy is
/// smooth where the most inverted tet is, tiny when none is inverted.
pub fn initial_epsilon(min_det: f64) -> f64 {
    (EPS_MIN * EPS_MIN + 0.04 * min_det.min(0.0).powi(2)).sqrt()
}

/// The next regularization parameter after a minimization lowered the
/// energy from `before` to `after` at `eps`, with smallest determinant
/// `min_det`: chi at `min_det` shrinks by the relative decrease (at least
/// a tenth), so eps falls fast while the minimization makes progress.
pub fn next_epsilon(eps: f64, min_det: f64, before: f64, after: f64) -> f64 {
    let sigma = if before > 0.0 && after.is_finite() {
        (1.0 - after / before).max(0.1)
    } else {
        0.1
    };
    let mu = (1.0 - sigma) * chi(min_det, eps);
    if min_det < mu {
        (2.0 * (mu * (mu - min_det)).sqrt()).max(EPS_MIN)
    } else {
        EPS_MIN
    }
}

/// Settings of [`untangle`].
#[derive(Debug, Clone, PartialEq)]
pub struct UntangleOptions {
    /// Weight of the volume term against the shape term, in [0, 1].
    pub lambda: f64,
    /// L-BFGS iterations in total at most.
    pub max_iterations: usize,
    /// L-BFGS iterations per value of eps at most.
    pub inner_iterations: usize,
    /// Converged once one minimization lowers the energy by less than this
    /// fraction (and no tet is inverted).
    pub tolerance: f64,
    /// L-BFGS correction pairs.
    pub memory: usize,
    /// End as soon as no tet is inverted, without waiting for convergence.
    pub stop_when_injective: bool,
    /// The reference tets.
    pub reference: Reference,
    /// Give up (stalled) once this many values of eps in a row have not
    /// lowered the number of inverted tets: tets the constraints lock
    /// inverted (an infeasible labelling) would otherwise run to the cap.
    pub patience: usize,
    /// A first cap that only a run near injectivity goes past, up to
    /// `max_iterations` (`None`: `max_iterations` is the only cap).
    pub extension: Option<Extension>,
}

/// When a run goes on past a first cap: [`UntangleOptions::extension`].
/// The cap is checked after each value of eps, so a run that stops there
/// ends with the first value of eps that reaches it, its minimization not
/// cut short.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extension {
    /// The first cap, in L-BFGS iterations.
    pub after: usize,
    /// The run goes on when, at the first cap, at most this fraction of
    /// the tets inverted at its start are still inverted,
    pub fraction: f64,
    /// or at most this many.
    pub few: usize,
}

impl Default for UntangleOptions {
    fn default() -> Self {
        UntangleOptions {
            lambda: 1.0 / 128.0,
            max_iterations: 20_000,
            inner_iterations: 20,
            tolerance: 1e-5,
            memory: 10,
            stop_when_injective: false,
            reference: Reference::Input,
            patience: 50,
            extension: None,
        }
    }
}

/// Why [`untangle`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// No tet inverted and the energy converged.
    Converged,
    /// No tet inverted (with `stop_when_injective`).
    Injective,
    /// The iteration cap was reached.
    IterationCap,
    /// Tets stay inverted and nothing changes any more: at the smallest
    /// eps the energy no longer decreases, or the number of inverted tets
    /// has not fallen for [`UntangleOptions::patience`] values of eps.
    Stalled,
}

impl StopReason {
    /// A short name for reports.
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Converged => "converged",
            StopReason::Injective => "injective",
            StopReason::IterationCap => "iteration_cap",
            StopReason::Stalled => "stalled",
        }
    }
}

/// Where a run is, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UntangleStatus {
    /// Values of eps minimized so far.
    pub outer_iterations: usize,
    /// L-BFGS iterations so far.
    pub iterations: usize,
    /// Energy evaluations so far.
    pub evaluations: usize,
    /// Tets with det J <= 0 now.
    pub inverted: usize,
    /// The smallest det J now.
    pub min_det: f64,
    /// The current eps.
    pub epsilon: f64,
}

/// The outcome of [`untangle`].
#[derive(Debug, Clone, PartialEq)]
pub struct UntangleResult {
    /// The free coordinates at the end.
    pub x: Vec<f64>,
    /// Status at the start (iterations 0).
    pub before: UntangleStatus,
    /// Status at the end.
    pub after: UntangleStatus,
    /// The energy at the end, at eps = [`EPS_MIN`].
    pub energy: f64,
    /// Why it stopped.
    pub stop: StopReason,
}

/// The cap a run starts with: the extension's first one, if any.
fn first_cap(options: &UntangleOptions) -> usize {
    (options.extension).map_or(options.max_iterations, |e| {
        e.after.min(options.max_iterations)
    })
}

/// The cap after `cap` for a run that reached it with `inverted` of the
/// `at_start` tets it began with inverted: `max_iterations` from the first
/// cap when the extension lets it go on, else `None` (it stops).
fn next_cap(
    options: &UntangleOptions,
    cap: usize,
    inverted: usize,
    at_start: usize,
) -> Option<usize> {
    let near = (options.extension)
        .is_some_and(|e| inverted <= e.few || inverted as f64 <= e.fraction * at_start as f64);
    (cap < options.max_iterations && near).then_some(options.max_iterations)
}

/// Minimizes the foldover-free energy over the free coordinates of
/// `reduced`, starting from `x` (e.g. [`ReducedMap::initial`]). `cancel`
/// runs every iteration, `progress` after every value of eps.
/// Deterministic: the same input gives the same result bit for bit.
pub fn untangle(
    reduced: &ReducedMap,
    energy: &FoldoverFreeEnergy,
    mut x: Vec<f64>,
    options: &UntangleOptions,
    cancel: &dyn Fn() -> Result<(), StageError>,
    progress: &dyn Fn(&UntangleStatus),
) -> Result<UntangleResult, StageError> {
    let chart_count = reduced.gluing.vertex_count();
    let mut canonical = Vec::new();
    let mut positions = vec![Vec3::zeros(); chart_count];
    // Scratch buffers for the objective, reused by every evaluation.
    let (mut eval_canonical, mut eval_positions) = (Vec::new(), vec![Vec3::zeros(); chart_count]);
    let mut eval_gradient = vec![Vec3::zeros(); chart_count];
    let mut eval_scratch = EnergyScratch::default();
    reduced.chart_positions(&x, &mut canonical, &mut positions);
    let (min_det, inverted) = energy.min_det(&positions);
    let mut eps = initial_epsilon(min_det);
    let before = UntangleStatus {
        outer_iterations: 0,
        iterations: 0,
        evaluations: 0,
        inverted,
        min_det,
        epsilon: eps,
    };
    let mut status = before;
    let mut stop = StopReason::IterationCap;
    let lbfgs = |remaining: usize| LbfgsOptions {
        memory: options.memory,
        max_iterations: remaining.min(options.inner_iterations.max(1)),
        relative_decrease: options.tolerance * 1e-2,
        first_step: 0.1 * energy.length_scale(),
    };
    let (mut fewest_inverted, mut since_fewer) = (inverted, 0usize);
    let mut cap = first_cap(options);
    loop {
        if status.iterations >= cap {
            let Some(next) = next_cap(options, cap, status.inverted, before.inverted) else {
                break;
            };
            cap = next;
        }
        if options.stop_when_injective && status.inverted == 0 {
            stop = StopReason::Injective;
            break;
        }
        let objective = |v: &[f64], g: &mut [f64]| {
            reduced.chart_positions(v, &mut eval_canonical, &mut eval_positions);
            let e = energy.value_and_gradient_with(
                &eval_positions,
                eps,
                &mut eval_gradient,
                &mut eval_scratch,
            );
            reduced.pull_back(&eval_gradient, &mut eval_canonical, g);
            e
        };
        let outcome = minimize(
            &mut x,
            objective,
            &lbfgs(options.max_iterations - status.iterations),
            cancel,
        )?;
        reduced.chart_positions(&x, &mut canonical, &mut positions);
        let (min_det, inverted) = energy.min_det(&positions);
        status.outer_iterations += 1;
        // A minimization that cannot move still counts, so the cap ends every run.
        status.iterations += outcome.iterations.max(1);
        status.evaluations += outcome.evaluations;
        status.inverted = inverted;
        status.min_det = min_det;
        let decrease = outcome.initial_value - outcome.final_value;
        if inverted == 0 && decrease <= options.tolerance * outcome.final_value.abs() {
            stop = StopReason::Converged;
            break;
        }
        if eps <= EPS_MIN && decrease <= options.tolerance * outcome.final_value.abs() {
            // The barrier is as sharp as it gets and no longer moves: the
            // tets still inverted cannot be freed by this map's unknowns.
            stop = StopReason::Stalled;
            break;
        }
        if inverted < fewest_inverted || inverted == 0 {
            (fewest_inverted, since_fewer) = (inverted, 0);
        } else {
            since_fewer += 1;
            if since_fewer >= options.patience.max(1) {
                stop = StopReason::Stalled;
                break;
            }
        }
        eps = next_epsilon(eps, min_det, outcome.initial_value, outcome.final_value);
        if inverted == 0 {
            // Injective: the exact barrier from here on keeps it so and
            // lifts the smallest determinants, which a large eps ignores.
            eps = EPS_MIN;
        }
        status.epsilon = eps;
        progress(&status);
    }
    if options.stop_when_injective && status.inverted == 0 {
        stop = StopReason::Injective;
    }
    let value = energy.value(&positions, EPS_MIN);
    Ok(UntangleResult {
        x,
        before,
        after: status,
        energy: value,
        stop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi_is_positive_smooth_and_tends_to_the_determinant() {
        for &eps in &[1e-3, 0.1, 1.0] {
            for &d in &[-10.0, -1.0, -1e-3, 0.0, 1e-3, 1.0, 10.0] {
                let c = chi(d, eps);
                assert!(c > 0.0, "chi({d}, {eps}) = {c}");
                let h = 1e-6;
                let fd = (chi(d + h, eps) - chi(d - h, eps)) / (2.0 * h);
                assert!(
                    (fd - chi_derivative(d, eps)).abs() < 1e-6,
                    "chi' at {d}, {eps}"
                );
            }
        }
        assert!((chi(2.0, 1e-9) - 2.0).abs() < 1e-15);
        assert!(chi(-2.0, 1e-3) < 1e-6);
    }

    #[test]
    fn tet_energy_gradient_matches_finite_differences() {
        let js = [
            Matrix3::new(1.0, 0.2, -0.1, 0.0, 0.9, 0.3, 0.1, -0.2, 1.1),
            Matrix3::new(-0.5, 0.2, 0.4, 0.3, 1.2, -0.7, 0.8, 0.1, 0.6), // inverted
            Matrix3::new(2.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1e-4),  // nearly flat
        ];
        for j in js {
            for &(eps, lambda) in &[(1e-2, 0.5), (0.3, 1.0 / 128.0), (1e-4, 0.0)] {
                let (_, g) = tet_energy(&j, eps, lambda);
                for r in 0..3 {
                    for c in 0..3 {
                        let h = 1e-8 * (1.0 + j[(r, c)].abs());
                        let mut jp = j;
                        jp[(r, c)] += h;
                        let mut jm = j;
                        jm[(r, c)] -= h;
                        let fd = (tet_energy(&jp, eps, lambda).0 - tet_energy(&jm, eps, lambda).0)
                            / (2.0 * h);
                        let tol = 1e-5 * (1.0 + fd.abs());
                        assert!(
                            (fd - g[(r, c)]).abs() < tol,
                            "J {j} eps {eps}: d/dJ[{r},{c}] {} vs {fd}",
                            g[(r, c)]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_identity_is_the_minimum_of_the_unregularized_energy() {
        let (e, g) = tet_energy(&Matrix3::identity(), EPS_MIN, 0.5);
        assert!((e - (0.5 * 3.0 + 0.5 * 2.0)).abs() < 1e-8, "{e}");
        assert!(g.amax() < 1e-8, "{g}");
    }

    /// The energy and gradient as one loop over the tets computes them.
    fn serial_value_and_gradient(
        energy: &FoldoverFreeEnergy,
        x: &[Vec3],
        eps: f64,
        gradient: &mut [Vec3],
    ) -> f64 {
        gradient.fill(Vec3::zeros());
        let mut total = 0.0;
        for &t in &energy.active {
            let tet = &energy.tets[t];
            let (e, g) = tet_energy(&energy.jacobian(t, x), eps, energy.lambda);
            total += energy.weight[t] * e;
            let gx = (g * energy.weight[t]) * energy.inverse_reference[t].transpose();
            let (g1, g2, g3) = (
                gx.column(0).into_owned(),
                gx.column(1).into_owned(),
                gx.column(2).into_owned(),
            );
            gradient[tet[1]] += g1;
            gradient[tet[2]] += g2;
            gradient[tet[3]] += g3;
            gradient[tet[0]] -= g1 + g2 + g3;
        }
        total
    }

    #[test]
    fn the_parallel_energy_and_gradient_equal_the_serial_loop() {
        // 6 * 12^3 = 10368 tets: several chunks, the last one short.
        let mesh = polycube_testkit::kuhn_cube(12);
        let chart = Chart {
            tet_vertices: mesh.tets().to_vec(),
            vertex_origin: (0..mesh.vertex_count()).collect(),
        };
        // A smooth stretch plus a deterministic shake that inverts some tets.
        let x: Vec<Vec3> = mesh
            .positions()
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let h = ((i as f64) * 12.9898).sin() * 43758.5453;
                let shake = 0.08 * (h - h.floor() - 0.5);
                Vec3::new(2.0 * p.x + shake, p.y + p.x * p.x, p.z - shake)
            })
            .collect();
        let mut energy = FoldoverFreeEnergy::new(&mesh, &chart, &x, 0.3, Reference::Input).unwrap();
        energy.exclude(&[3, 500, 4097]);
        let (_, inverted) = energy.min_det(&x);
        assert!(inverted > 0, "the test map inverts tets");
        let serial_inverted = energy
            .active
            .iter()
            .filter(|&&t| !(energy.jacobian(t, &x).determinant() > 0.0))
            .count();
        assert_eq!(inverted, serial_inverted);
        let n = x.len();
        let mut scratch = EnergyScratch::default();
        for eps in [1e-1, 1e-3, EPS_MIN] {
            let (mut serial, mut parallel) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
            let e_serial = serial_value_and_gradient(&energy, &x, eps, &mut serial);
            let e_parallel = energy.value_and_gradient_with(&x, eps, &mut parallel, &mut scratch);
            assert!((e_parallel - e_serial).abs() <= 1e-12 * e_serial.abs());
            assert!((energy.value(&x, eps) - e_serial).abs() <= 1e-12 * e_serial.abs());
            let scale = serial.iter().map(|g| g.norm()).fold(0.0, f64::max);
            for (a, b) in serial.iter().zip(&parallel) {
                assert!((a - b).norm() <= 1e-12 * scale, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn epsilon_falls_while_tets_are_inverted_and_bottoms_out_after() {
        let eps = initial_epsilon(-2.0);
        assert!((eps - 0.4).abs() < 1e-9);
        let next = next_epsilon(eps, -1.0, 10.0, 5.0);
        // chi at the smallest determinant halves with a halved energy.
        assert!((chi(-1.0, next) - 0.5 * chi(-1.0, eps)).abs() < 1e-12);
        assert_eq!(next_epsilon(eps, 2.0, 10.0, 9.99), EPS_MIN);
        assert_eq!(initial_epsilon(0.3), EPS_MIN);
    }
}
