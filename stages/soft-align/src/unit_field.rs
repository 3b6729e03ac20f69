//! The smoothest field of *unit* quaternions per tet (Sec. 5.1-5.2 before
//! the paper's relaxation): minimise `q^T M q` subject to `|q_i| = 1` for
//! every tet, by projected inverse iteration
//! `q <- normalise_i((M + s I)^-1 q)` from the previous field, each inverse
//! applied only approximately (a few preconditioned conjugate gradient
//! steps from the previous image) and the iterates mixed by Anderson
//! acceleration. With exact inverses this is the convex-concave procedure
//! for `E(z) = z^T (M + s I) z / 2 - sum_i |z_i|` (the concave term is
//! replaced by its tangent `-sum_i q_i . z_i` at `q_i = z_i / |z_i|`, whose
//! minimiser is `z = (M + s I)^-1 q`), so `E` decreases and a fixed point is
//! a stationary point of `E`; the field is the direction of `z` per tet.
//! The reward for magnitude is linear and per tet, so the optimum spreads
//! over every tet rather than concentrating where the field is cheapest.
//!
//! Why not the relaxed eigenvector itself: with one global norm, a field
//! that vanishes satisfies every homogeneous constraint `A_i q_i = 0`, so
//! once the labelled part of a model cannot be aligned without turning
//! (a torus or a knot being unrolled) the eigenvector moves its mass to the
//! unlabelled part and decays to nothing on the labelled one. Measured on
//! `knot` after 33 rounding steps: the smallest per-tet magnitude is 1e-8 of
//! the median and 10% of the tets are below 3e-7, far under the solver's
//! accuracy, so the normalised field there is noise and the labels fall
//! apart (174 patches, 131 corners); on `torus` the median magnitude falls
//! to 1e-3 of the largest, which is why only very tight tolerances kept it
//! right. Normalising every tet after every inverse iteration keeps the
//! field unit everywhere, so no part of it is exponentially small and the
//! inner solves need no tight tolerance.

use polycube_pipeline::StageError;

use crate::multigrid::Multigrid;
use crate::pcg::PcgScratch;
use crate::quaternion::{Quat, normalized};
use crate::quaternion_field::{FieldSolution, FieldSystem};

/// An approximate `(M + s I)^-1` for one system.
pub trait ShiftedInverse {
    /// `out <- (M + s I)^-1 rhs`, starting from `out` as the initial guess
    /// when the method is iterative; returns the inner iterations used.
    fn solve(&mut self, rhs: &[f64], out: &mut [f64]) -> Result<usize, StageError>;
}

/// `(M + s I)^-1` by a Cholesky factor of `M + s I`.
#[derive(Debug)]
pub struct ExactInverse(pub crate::sparse_cholesky::CholeskyFactor);

impl ShiftedInverse for ExactInverse {
    fn solve(&mut self, rhs: &[f64], out: &mut [f64]) -> Result<usize, StageError> {
        out.copy_from_slice(rhs);
        self.0.solve_in_place(out, 1);
        Ok(1)
    }
}

/// `(M + s I)^-1` by conjugate gradients preconditioned with a multigrid
/// cycle, to a relative residual, on vectors in the hierarchy's own tet
/// order ([`Multigrid::to_internal`]): the sweeps over the matrix then stay
/// in cache, which the input's numbering does not allow.
#[derive(Debug)]
pub struct MultigridInverse {
    /// The cycle for `M + s I`, which also holds that matrix.
    pub multigrid: Multigrid,
    /// Relative residual to reach.
    pub tolerance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    scratch: PcgScratch,
}

impl MultigridInverse {
    /// Solves with `multigrid` to a relative residual of `tolerance`, in
    /// at most `max_iterations`.
    pub fn new(multigrid: Multigrid, tolerance: f64, max_iterations: usize) -> Self {
        MultigridInverse {
            multigrid,
            tolerance,
            max_iterations,
            scratch: PcgScratch::default(),
        }
    }
}

impl ShiftedInverse for MultigridInverse {
    fn solve(&mut self, rhs: &[f64], out: &mut [f64]) -> Result<usize, StageError> {
        let mg = &self.multigrid;
        let fine = mg.fine_matrix();
        let (iterations, _) = crate::pcg::pcg(
            &mut self.scratch,
            &|x: &[f64], y: &mut [f64]| fine.apply(x, y),
            &mut |r: &[f64], z: &mut [f64]| mg.apply_internal(r, z),
            rhs,
            out,
            self.tolerance,
            self.max_iterations,
        );
        Ok(iterations)
    }
}

/// `(M + s I)^-1` by conjugate gradients preconditioned with the scalar
/// Laplacian factor applied per component (see
/// [`crate::field_eigenvector::FieldPreconditioner::Scalar`]).
#[derive(Debug)]
pub struct ScalarInverse<'a> {
    /// The system `M`.
    pub system: &'a FieldSystem<'a>,
    /// The shift `s`.
    pub shift: f64,
    /// The scalar factor.
    pub preconditioner: crate::field_eigenvector::FieldPreconditioner,
    /// Relative residual to reach.
    pub tolerance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

impl ShiftedInverse for ScalarInverse<'_> {
    fn solve(&mut self, rhs: &[f64], out: &mut [f64]) -> Result<usize, StageError> {
        let (system, shift) = (self.system, self.shift);
        let apply = |x: &[f64], y: &mut [f64]| {
            system.apply(x, y);
            for (yi, xi) in y.iter_mut().zip(x) {
                *yi += shift * xi;
            }
        };
        let pre = &self.preconditioner;
        let mut scratch = Vec::new();
        let (iterations, _) = crate::pcg::pcg(
            &mut crate::pcg::PcgScratch::default(),
            &apply,
            &mut |r: &[f64], z: &mut [f64]| {
                z.copy_from_slice(r);
                pre.apply(z, &mut scratch);
            },
            rhs,
            out,
            self.tolerance,
            self.max_iterations,
        );
        Ok(iterations)
    }
}

/// When the iteration stops.
#[derive(Debug, Clone, Copy)]
pub struct UnitFieldOptions {
    /// Stop once no tet's rotation changes by more than this angle (radians)
    /// in one iteration.
    pub tolerance: f64,
    /// Iteration limit; reaching it is not an error (each iterate is a
    /// valid unit field).
    pub max_iterations: usize,
    /// Iterates mixed by Anderson acceleration (0: plain iteration).
    pub memory: usize,
}

/// Entries per chunk of the history's passes (a multiple of 4: whole tets).
const CHUNK: usize = 512;

/// The last differences of Anderson acceleration: per column the change of
/// the iterate `g`, of the residual `f = g - x` and of the image `y`, with
/// the Gram matrix of the residual changes kept up to date column by column.
#[derive(Debug, Default)]
struct AndersonHistory {
    columns: std::collections::VecDeque<[Vec<f64>; 3]>,
    gram: std::collections::VecDeque<std::collections::VecDeque<f64>>,
    spare: Vec<[Vec<f64>; 3]>,
}

impl AndersonHistory {
    /// Forgets every column (their buffers are kept for reuse).
    fn clear(&mut self) {
        self.spare.extend(self.columns.drain(..));
        self.gram.clear();
    }

    /// A buffer for the next column, evicting the oldest one beyond `memory`.
    fn buffer(&mut self, memory: usize, len: usize) -> [Vec<f64>; 3] {
        if self.columns.len() >= memory {
            self.gram.pop_front();
            for row in &mut self.gram {
                row.pop_front();
            }
            if let Some(c) = self.columns.pop_front() {
                return c;
            }
        }
        self.spare
            .pop()
            .unwrap_or_else(|| [vec![0.0; len], vec![0.0; len], vec![0.0; len]])
    }

    /// Adds `column` (its Gram entries from one pass over the residual
    /// changes, which also gives every column's product with `f`) and
    /// returns the weights `gamma` minimising `|f - sum_k gamma_k df_k|`,
    /// by the (regularised) normal equations of the few columns. Each
    /// product is summed in index order, as a separate dot product would be.
    fn push_and_weigh(&mut self, column: [Vec<f64>; 3], f: &[f64]) -> Option<Vec<f64>> {
        let m = self.columns.len();
        let new = &column[1];
        let (mut with_new, mut with_f) = (vec![0.0; m + 1], vec![0.0; m + 1]);
        // In chunks that stay in the first-level cache while every column
        // passes over them, each sum carried from chunk to chunk.
        for start in (0..new.len()).step_by(CHUNK) {
            let at = start..(start + CHUNK).min(new.len());
            let (d, fc) = (&new[at.clone()], &f[at.clone()]);
            for (k, c) in self
                .columns
                .iter()
                .chain(std::iter::once(&column))
                .enumerate()
            {
                let (mut a, mut b) = (with_new[k], with_f[k]);
                for ((ci, di), fi) in c[1][at.clone()].iter().zip(d).zip(fc) {
                    a += ci * di;
                    b += ci * fi;
                }
                (with_new[k], with_f[k]) = (a, b);
            }
        }
        for (row, &d) in self.gram.iter_mut().zip(&with_new) {
            row.push_back(d);
        }
        self.gram.push_back(with_new.into());
        self.columns.push_back(column);
        self.weights(&with_f)
    }

    /// The weights from the columns' products with the residual.
    fn weights(&self, with_f: &[f64]) -> Option<Vec<f64>> {
        let m = self.columns.len();
        if m == 0 {
            return None;
        }
        let mut a = nalgebra::DMatrix::<f64>::from_fn(m, m, |i, j| self.gram[i][j]);
        let rhs = nalgebra::DVector::<f64>::from_column_slice(with_f);
        let trace: f64 = (0..m).map(|i| a[(i, i)]).sum();
        for i in 0..m {
            a[(i, i)] += 1e-10 * trace + 1e-300;
        }
        let gamma = a.cholesky()?.solve(&rhs);
        gamma
            .iter()
            .all(|g| g.is_finite())
            .then(|| gamma.iter().copied().collect())
    }

    /// `x -= sum_k gamma_k dg_k` and `y -= sum_k gamma_k dy_k`, then every
    /// tet's quaternion of `x` normalised, chunk by chunk.
    fn mix(&self, gamma: &[f64], x: &mut [f64], y: &mut [f64]) {
        let (mut dx, mut dy) = ([0.0; CHUNK], [0.0; CHUNK]);
        for start in (0..x.len()).step_by(CHUNK) {
            let at = start..(start + CHUNK).min(x.len());
            let len = at.len();
            dx[..len].fill(0.0);
            dy[..len].fill(0.0);
            // Each entry's sums over the columns in column order.
            for (g, c) in gamma.iter().zip(&self.columns) {
                for (j, i) in at.clone().enumerate() {
                    dx[j] += g * c[0][i];
                    dy[j] += g * c[2][i];
                }
            }
            for (j, i) in at.clone().enumerate() {
                x[i] -= dx[j];
                y[i] -= dy[j];
            }
            for xt in x[at].chunks_exact_mut(4) {
                let q = normalized(&[xt[0], xt[1], xt[2], xt[3]]);
                xt.copy_from_slice(&q);
            }
        }
    }
}

/// The angle of the rotation between unit quaternions `p` and `q`, from
/// the chord between them (the arc cosine of their dot product cannot
/// resolve angles below about 1e-8).
pub fn rotation_angle(p: &Quat, q: &Quat) -> f64 {
    angle_of_chord(squared_chord(p, q))
}

/// The squared chord between `p` and the nearer of `q` and `-q`.
fn squared_chord(p: &Quat, q: &Quat) -> f64 {
    let d: f64 = (0..4).map(|k| p[k] * q[k]).sum();
    let s = if d < 0.0 { -1.0 } else { 1.0 };
    (0..4).map(|k| (p[k] - s * q[k]).powi(2)).sum::<f64>()
}

/// The rotation angle of unit quaternions a squared chord apart.
fn angle_of_chord(squared: f64) -> f64 {
    4.0 * (0.5 * squared.sqrt()).min(1.0).asin()
}

/// What [`solve_unit_field`] returns.
#[derive(Debug, Clone)]
pub struct UnitFieldResult {
    /// The field.
    pub solution: FieldSolution,
    /// Inner iterations of the inverse, summed.
    pub inner_iterations: usize,
    /// The last image `(M + s I)^-1 q` before normalising; the field is its
    /// per-tet direction.
    pub image: Vec<f64>,
}

/// The first initial guess of a solve from `start` (one quaternion per
/// tet): `start` scaled by the inverse Rayleigh quotient of `system`,
/// exact when `start` is an eigenvector. (The last image of the previous
/// rounding step is a worse guess, measured: 8-25% more iterations on the
/// 50K-tet knot, torus and sphere; the new constraints change its scale
/// where they act.)
pub fn initial_image(system: &FieldSystem, start: &[Quat]) -> Vec<f64> {
    let x: Vec<f64> = start.iter().flat_map(|q| normalized(q)).collect();
    let rq = if x.len() == system.dimension() {
        rayleigh_quotient(system, &x)
    } else {
        0.0
    };
    let scale = if rq > 0.0 { 1.0 / rq } else { 1.0 };
    x.iter().map(|v| scale * v).collect()
}

/// Runs projected inverse iteration from `start` (one unit quaternion per
/// tet). `inverse` applies `(M + s I)^-1`, from `image` as its first
/// initial guess (see [`initial_image`]); `check` may abort. The result's
/// `eigenvalue` is left at zero for the caller, who has `M`.
pub fn solve_unit_field(
    start: &[Quat],
    image: Vec<f64>,
    inverse: &mut dyn ShiftedInverse,
    options: &UnitFieldOptions,
    check: &dyn Fn() -> Result<(), StageError>,
) -> Result<UnitFieldResult, StageError> {
    let n = start.len();
    if image.len() != 4 * n {
        return Err(StageError::Failed(format!(
            "an initial image of {} values for {n} tets",
            image.len()
        )));
    }
    let mut x: Vec<f64> = start
        .iter()
        .flat_map(|q| normalized(q).into_iter())
        .collect();
    let mut y = image;
    let mut iterations = 0;
    let mut inner = 0;
    let mut change = f64::INFINITY;
    // Anderson acceleration: the iteration converges linearly (measured on
    // `torus`: the change shrinks by 0.87 per iteration), slowed by a few
    // soft modes; mixing the last iterates cancels them.
    let mut history = AndersonHistory::default();
    // The last plain iterate g, its residual f = g - x and its image y.
    let mut previous = [vec![0.0; 4 * n], vec![0.0; 4 * n], vec![0.0; 4 * n]];
    let mut have_previous = false;
    let mut best_residual = f64::INFINITY;
    while iterations < options.max_iterations && change > options.tolerance {
        check()?;
        // The previous image is the initial guess: the new one approaches it
        // as the field converges.
        inner += inverse.solve(&x, &mut y)?;
        let mut column =
            (have_previous && options.memory > 0).then(|| history.buffer(options.memory, 4 * n));
        let step = plain_iterate(&mut x, &y, &mut previous, column.as_mut());
        change = step.change;
        if !step.finite {
            return Err(StageError::Failed(
                "the quaternion field solve produced non-finite values".into(),
            ));
        }
        let f_last = &previous[1];
        iterations += 1;
        let residual = step.residual;
        let restart = residual > 2.0 * best_residual;
        best_residual = best_residual.min(residual);
        have_previous = true;
        let gamma = match column {
            // The mixture went astray: restart from the plain iterate.
            Some(d) if restart => {
                history.clear();
                history.spare.push(d);
                None
            }
            Some(d) => history.push_and_weigh(d, f_last),
            None => {
                if restart {
                    history.clear();
                }
                None
            }
        };
        if let Some(gamma) = gamma {
            history.mix(&gamma, &mut x, &mut y);
        }
    }
    // The result is the last plain iterate with its image (whose
    // directions it is), not the mixture formed after it.
    let (field, image) = if have_previous {
        let [g, _, y] = previous;
        (g, y)
    } else {
        (x, y)
    };
    let quaternions: Vec<Quat> = field
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    Ok(UnitFieldResult {
        solution: FieldSolution {
            eigenvalue: 0.0,
            quaternions,
            iterations,
            relative_residual: change,
            converged: change <= options.tolerance,
        },
        inner_iterations: inner,
        image,
    })
}

/// What one plain iterate gave ([`plain_iterate`]).
struct PlainIterate {
    /// The largest rotation of a tet (radians).
    change: f64,
    /// `|g - x|`.
    residual: f64,
    /// Whether the image was finite.
    finite: bool,
}

/// One pass over the tets: the plain iterate g (the image `y` normalised
/// per tet), how far it turned each tet, its residual f = g - x and, given
/// a `column`, the differences to the `previous` (g, f, y), the history's
/// next column; then g, f and y become the previous ones and g the next x.
fn plain_iterate(
    x: &mut [f64],
    y: &[f64],
    previous: &mut [Vec<f64>; 3],
    mut column: Option<&mut [Vec<f64>; 3]>,
) -> PlainIterate {
    let [g_last, f_last, y_last] = previous;
    let (mut finite, mut residual_squared, mut largest_chord) = (true, 0.0, 0.0f64);
    for t in 0..x.len() / 4 {
        let at = 4 * t..4 * t + 4;
        let old = [x[4 * t], x[4 * t + 1], x[4 * t + 2], x[4 * t + 3]];
        let raw = [y[4 * t], y[4 * t + 1], y[4 * t + 2], y[4 * t + 3]];
        finite &= raw.iter().all(|v| v.is_finite());
        // A tet the inverse maps to (numerically) zero keeps its rotation.
        let scale = raw.iter().map(|c| c * c).sum::<f64>().sqrt();
        let new = if scale > 1e-300 {
            normalized(&raw)
        } else {
            old
        };
        largest_chord = largest_chord.max(squared_chord(&old, &new));
        for (k, i) in at.enumerate() {
            let f = new[k] - old[k];
            residual_squared += f * f;
            if let Some(d) = column.as_deref_mut() {
                d[0][i] = new[k] - g_last[i];
                d[1][i] = f - f_last[i];
                d[2][i] = y[i] - y_last[i];
            }
            g_last[i] = new[k];
            f_last[i] = f;
            y_last[i] = y[i];
            x[i] = new[k];
        }
    }
    PlainIterate {
        // The angle grows with the chord, so the largest chord gives the
        // largest angle: one arc sine per iteration, not one per tet.
        change: angle_of_chord(largest_chord),
        residual: residual_squared.sqrt(),
        finite,
    }
}

/// `x^T M x / x^T x`.
pub fn rayleigh_quotient(system: &FieldSystem, x: &[f64]) -> f64 {
    let mut mx = vec![0.0; x.len()];
    system.apply(x, &mut mx);
    let num: f64 = x.iter().zip(&mx).map(|(a, b)| a * b).sum();
    let den: f64 = x.iter().map(|a| a * a).sum();
    if den > 0.0 { num / den } else { 0.0 }
}

#[cfg(test)]
#[path = "unit_field_tests.rs"]
mod tests;
