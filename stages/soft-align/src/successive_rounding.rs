//! Successive rounding of the axis labels (Sec. 5): starting from a seed
//! pair at the most right-angled edge, every iteration fixes the unlabelled
//! boundary facets next to labelled ones (and those within a geodesic
//! `reach` of them) to the axis closest to their normal under the current
//! map f, re-checks earlier choices, and re-solves the quaternion field
//! (Sec. 5.1-5.2) and the map (Sec. 5.3). Voids follow the outer boundary.
//!
//! Two refinements keep the labels clean when a step fixes several rings:
//! front facets are decided nearest first, by the mapped normal of their
//! ring of facets, a near tie going to the axis more labelled neighbours
//! carry; and re-checking relabels isolated facets (a patch of one) by
//! their ring. Measured without them at the default reach: `sphere-50k`
//! gets 12 patches and 13 corners (six patches of one or two facets),
//! `torus` 5 patches (one of a single facet); with them 6 / 8 and 4 / 0.
//!
//! Every choice depends on element indices and intrinsic geometry only, so
//! the labels do not depend on the input's orientation.

use std::time::Instant;

use polycube_mesh::{NONE, PreparedMesh, Vec3};
use polycube_pipeline::{Axis, Chart, Cut, StageError};

use crate::boundary_chart::BoundaryChart;
use crate::poisson_map::PoissonSystem;
use crate::quaternion::Quat;
use crate::quaternion_field::{Alignment, FieldGraph};

pub use crate::field_solve::{FieldSolver, SolveStats, SolverCache, solve_for_labels};

/// Parameters of stage I.
#[derive(Debug, Clone)]
pub struct RoundingParams {
    /// Alignment penalty omega (Sec. 5.2; default 10).
    pub omega: f64,
    /// Re-check labels fixed earlier every iteration.
    pub recheck: bool,
    /// How often one facet's label may change by re-checking (re-checking
    /// can cycle: facets flipping back and forth).
    pub max_label_changes: u32,
    /// Iterations per call; 0 runs to completion.
    pub max_steps: usize,
    /// Besides the ring of neighbours (the paper's front), each iteration
    /// also fixes the facets within this geodesic distance of that ring, as
    /// a fraction of the square root of the boundary area (0: one ring per
    /// iteration). A distance rather than a number of rings keeps the
    /// number of iterations independent of the resolution.
    pub reach: f64,
    /// A front facet whose two closest axes lie within this angle (degrees)
    /// takes the one more of its labelled neighbours carry (0: always the
    /// closest).
    pub tie_angle: f64,
    /// Front facets are labelled by the normal of their ring of facets under
    /// f (see [`BoundaryChart::mapped_ring_normal`]) rather than their own.
    pub ring_normals: bool,
    /// Re-checking relabels a facet none of whose labelled neighbours share
    /// its label by the normal of its ring of facets under f.
    pub cure_islands: bool,
    /// Solve for a unit quaternion per tet ([`crate::unit_field`]) rather
    /// than the relaxed eigenvector ([`crate::field_eigenvector`]).
    pub unit_per_tet: bool,
    /// How the linear algebra is done.
    pub solver: FieldSolver,
    /// The shift `s` of `M + s I` (factorizations and multigrid), relative
    /// to the norm bound of `M`.
    pub shift: f64,
    /// Relaxed field: the eigensolver's relative residual.
    pub tolerance: f64,
    /// Relaxed field: eigensolver iterations per solve.
    pub max_solver_iterations: usize,
    /// Unit field: stop once no rotation moves by more than this (radians).
    pub angle_tolerance: f64,
    /// Unit field: iterations per solve.
    pub max_unit_iterations: usize,
    /// Unit field: iterates mixed by Anderson acceleration (0: none).
    pub anderson_memory: usize,
    /// Unit field, iterative solvers: conjugate gradient iterations per
    /// unit iteration, each warm-started from the previous image.
    pub inner_iterations: usize,
    /// Unit field, iterative solvers: the relative residual at which an
    /// inner solve stops early.
    pub inner_tolerance: f64,
    /// Multigrid: reuse a hierarchy (with its finest matrix updated) for up
    /// to this many solves (1: rebuild every solve, exactly, keeping its
    /// numbering, aggregates and the finest level's rows that the changed
    /// constraints do not reach; see [`crate::multigrid`]). Measured on `knot-50k` and `torus-50k`:
    /// reuse over 5 solves needs 1.7-1.9x the unit iterations of rebuilding
    /// every solve, which costs more than the builds it saves.
    pub refactor_every: usize,
    /// Multigrid: rebuild early once an inner solve needs more than this
    /// many iterations on average.
    pub refactor_iterations: usize,
}

impl Default for RoundingParams {
    fn default() -> Self {
        RoundingParams {
            omega: 10.0,
            recheck: true,
            max_label_changes: 3,
            max_steps: 0,
            reach: 0.05,
            tie_angle: 5.0,
            ring_normals: true,
            cure_islands: true,
            unit_per_tet: true,
            solver: FieldSolver::Multigrid,
            shift: 1e-9,
            tolerance: 1e-9,
            max_solver_iterations: 500,
            angle_tolerance: 3e-3,
            max_unit_iterations: 50,
            anderson_memory: 5,
            inner_iterations: 2,
            inner_tolerance: 1e-3,
            refactor_every: 1,
            refactor_iterations: 30,
        }
    }
}

/// Everything of a mesh and chart that does not change between steps,
/// including the factored Poisson matrix.
#[derive(Debug)]
pub struct Workspace {
    /// The dual graph without cut facets.
    pub graph: FieldGraph,
    /// The boundary in chart terms.
    pub boundary: BoundaryChart,
    /// The factored Poisson system.
    pub poisson: PoissonSystem,
    /// Outward unit normal of each boundary facet.
    normals: Vec<Vec3>,
    /// Tet of each boundary facet.
    tets: Vec<usize>,
    /// Square root of the boundary area.
    pub length_scale: f64,
    /// Seconds spent building it (mostly the Poisson factorization).
    pub setup_poisson_s: f64,
    /// Preconditioners kept between solves.
    pub solvers: SolverCache,
}

impl Workspace {
    /// Builds the workspace of `mesh` opened along `cut` (none: uncut).
    pub fn new(mesh: &PreparedMesh, cut: Option<&Cut>) -> Result<Self, StageError> {
        let tm = mesh.mesh();
        let uncut;
        let chart: &Chart = match cut {
            Some(c) if !c.chart.tet_vertices.is_empty() => &c.chart,
            Some(c) if !c.cut_facets.is_empty() => {
                return Err(StageError::precondition(
                    "the cut has cut facets but no chart",
                ));
            }
            _ => {
                uncut = crate::poisson_map::uncut_chart(tm);
                &uncut
            }
        };
        let conn = tm.conn();
        if conn.boundary.is_empty() {
            return Err(StageError::precondition(
                "the mesh has no boundary facets to label",
            ));
        }
        let graph = FieldGraph::new(tm, cut);
        let boundary = BoundaryChart::new(tm, &mesh.topology, chart);
        let start = Instant::now();
        let poisson = PoissonSystem::new(tm, chart)?;
        let setup_poisson_s = start.elapsed().as_secs_f64();
        let area: f64 = conn.boundary.iter().map(|b| b.area).sum();
        Ok(Workspace {
            graph,
            boundary,
            poisson,
            normals: conn.boundary.iter().map(|b| b.normal).collect(),
            tets: conn.boundary.iter().map(|b| b.tet).collect(),
            length_scale: area.sqrt(),
            setup_poisson_s,
            solvers: SolverCache::default(),
        })
    }

    /// The alignment constraints of `labels`.
    pub fn alignments(&self, labels: &[Option<Axis>]) -> Vec<Alignment> {
        labels
            .iter()
            .enumerate()
            .filter_map(|(b, l)| {
                l.map(|axis| Alignment {
                    tet: self.tets[b],
                    normal: self.normals[b],
                    axis,
                })
            })
            .collect()
    }
}

/// Where the labelling stands: the part of the pipeline state stage I owns.
#[derive(Debug, Clone)]
pub struct Labeling {
    /// Label per boundary facet.
    pub labels: Vec<Option<Axis>>,
    /// Label changes by re-checking, per facet.
    pub label_changes: Vec<u32>,
    /// Iterations done.
    pub iterations: usize,
    /// Every facet labelled and the last re-check changed nothing.
    pub complete: bool,
    /// The field for the current labels.
    pub quaternions: Vec<Quat>,
    /// The map for that field.
    pub map: Vec<Vec3>,
}

/// The labelling before any iteration: nothing fixed, the given field and map.
pub fn initial_labeling(ws: &Workspace, quaternions: Vec<Quat>, map: Vec<Vec3>) -> Labeling {
    let nb = ws.boundary.len();
    Labeling {
        labels: vec![None; nb],
        label_changes: vec![0; nb],
        iterations: 0,
        complete: false,
        quaternions,
        map,
    }
}

/// What one iteration did.
#[derive(Debug, Clone, Default)]
pub struct StepOutcome {
    /// Facets labelled for the first time.
    pub fixed: usize,
    /// Labels changed by re-checking.
    pub changed: usize,
    /// Whether the field and map were re-solved.
    pub solved: bool,
}

/// Runs one iteration of successive rounding on `state`.
pub fn rounding_step(
    ws: &Workspace,
    state: &mut Labeling,
    params: &RoundingParams,
    stats: &mut SolveStats,
    check: &dyn Fn() -> Result<(), StageError>,
) -> Result<StepOutcome, StageError> {
    let nb = ws.boundary.len();
    if state.labels.len() != nb || state.label_changes.len() != nb {
        return Err(StageError::precondition(format!(
            "labels for {} facets, but the mesh has {nb} boundary facets",
            state.labels.len()
        )));
    }
    let mut outcome = StepOutcome::default();
    let first = state.labels.iter().all(|l| l.is_none());
    let mut next = state.labels.clone();
    if !first && params.recheck {
        for b in 0..nb {
            let Some(old) = next[b] else { continue };
            if state.label_changes[b] >= params.max_label_changes {
                continue;
            }
            // The field's own image of the normal, not f's: the soft penalty
            // keeps it near the label unless the field really prefers another
            // axis, whereas f's normals also carry the map's integration
            // error, and re-checking by them cascades (measured on `torus`:
            // 947 changes and 194 patches instead of 0 and 4).
            let n = crate::quaternion::rotate(&state.quaternions[ws.tets[b]], &ws.normals[b]);
            let mut axis = Axis::closest(&n);
            // An isolated facet (two or more labelled chart neighbours, none
            // with its label) would be a patch of its own, and the penalty
            // holds the field to it; its ring of neighbours decides instead.
            let neighbours = ws.boundary.neighbors[b]
                .iter()
                .filter_map(|&s| if s == NONE { None } else { state.labels[s] });
            let (count, same) =
                neighbours.fold((0, 0), |(c, k), l| (c + 1, k + usize::from(l == old)));
            if params.cure_islands && axis == old && count >= 2 && same == 0 {
                axis = Axis::closest(&ws.boundary.mapped_ring_normal(b, &state.map));
            }
            if axis != old {
                next[b] = Some(axis);
                state.label_changes[b] += 1;
                outcome.changed += 1;
            }
        }
    }
    let labelled: Vec<bool> = next.iter().map(|l| l.is_some()).collect();
    // The component the front is on: the first one not fully labelled.
    let current = (0..nb)
        .filter(|&b| !labelled[b])
        .map(|b| ws.boundary.component[b])
        .min();
    if let Some(c) = current {
        let started = (0..nb).any(|b| labelled[b] && ws.boundary.component[b] == c);
        let reach = params.reach * ws.length_scale;
        let front = if started {
            ws.boundary.front(&labelled, c, reach)
        } else {
            Vec::new()
        };
        if !front.is_empty() {
            let tie = params.tie_angle.to_radians();
            for &b in &front {
                let n = if params.ring_normals {
                    ws.boundary.mapped_ring_normal(b, &state.map)
                } else {
                    ws.boundary.mapped_normal(b, &state.map)
                };
                next[b] = Some(front_axis(ws, &next, b, &n, tie));
            }
            outcome.fixed += front.len();
        } else {
            // A new seed: on the first outer surface two different axes fix
            // the frame; elsewhere (voids, a piece the seams cut off) the
            // frame exists, so the seed takes its axes from f.
            let pair = seed_pair(ws, &labelled, c);
            let free_frame = first && !ws.boundary.component_is_void[c];
            match pair {
                [a, b] if b != NONE && free_frame => {
                    next[a] = Some(Axis::PosX);
                    next[b] = Some(Axis::PosY);
                }
                [a, b] => {
                    for s in [a, b] {
                        if s != NONE {
                            next[s] = Some(closest_axis(ws, &state.map, s));
                        }
                    }
                    if free_frame {
                        // A single facet cannot fix the frame: give it +x and
                        // let the field settle the rotation about x.
                        next[a] = Some(Axis::PosX);
                    }
                }
            }
            outcome.fixed += [pair[0], pair[1]].iter().filter(|&&s| s != NONE).count();
        }
    }
    if outcome.fixed == 0 && outcome.changed == 0 {
        state.complete = true;
        return Ok(outcome);
    }
    let start = if first {
        None
    } else {
        Some(&state.quaternions[..])
    };
    let (solution, map) = solve_for_labels(ws, &next, start, params, stats, check)?;
    state.labels = next;
    state.quaternions = solution.quaternions;
    state.map = map;
    state.iterations += 1;
    outcome.solved = true;
    state.complete = state.labels.iter().all(|l| l.is_some()) && !params.recheck;
    Ok(outcome)
}

/// The label of front facet `b` with image normal `n`: the closest axis,
/// unless the second closest is within `tie` radians of it and more of the
/// facet's labelled chart neighbours carry that one. A near tie is a facet
/// on the border between two patches, where the map's element-level noise
/// would otherwise decide, and a facet that disagrees with all its
/// neighbours is a patch of its own.
fn front_axis(ws: &Workspace, labels: &[Option<Axis>], b: usize, n: &Vec3, tie: f64) -> Axis {
    let mut order: Vec<(f64, Axis)> = Axis::ALL
        .iter()
        .map(|&a| (a.vector().dot(n).clamp(-1.0, 1.0).acos(), a))
        .collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.index().cmp(&y.1.index())));
    let [(d0, best), (d1, second)] = [order[0], order[1]];
    if d1 - d0 >= tie {
        return best;
    }
    let votes = |a: Axis| {
        ws.boundary.neighbors[b]
            .iter()
            .filter(|&&s| s != NONE && labels[s] == Some(a))
            .count()
    };
    if votes(second) > votes(best) {
        second
    } else {
        best
    }
}

fn closest_axis(ws: &Workspace, map: &[Vec3], b: usize) -> Axis {
    let n = ws.boundary.mapped_normal(b, map);
    Axis::closest(&n)
}

/// The seed of an unstarted region of component `c`: its precomputed seed
/// pair when both facets are unlabelled, else the unlabelled facet of `c`
/// with the lowest index and its lowest unlabelled chart neighbour.
fn seed_pair(ws: &Workspace, labelled: &[bool], c: usize) -> [usize; 2] {
    if let Some([a, b]) = ws.boundary.seeds[c] {
        if !labelled[a] && !labelled[b] {
            return [a, b];
        }
    }
    let Some(a) = (0..labelled.len()).find(|&b| !labelled[b] && ws.boundary.component[b] == c)
    else {
        return [NONE, NONE];
    };
    let b = ws.boundary.neighbors[a]
        .iter()
        .copied()
        .filter(|&s| s != NONE && !labelled[s])
        .min()
        .unwrap_or(NONE);
    [a, b]
}

/// Runs up to `params.max_steps` iterations (0: to completion).
pub fn run_rounding(
    ws: &Workspace,
    state: &mut Labeling,
    params: &RoundingParams,
    stats: &mut SolveStats,
    check: &dyn Fn() -> Result<(), StageError>,
    progress: &dyn Fn(&Labeling),
) -> Result<(), StageError> {
    let mut steps = 0;
    while !state.complete && (params.max_steps == 0 || steps < params.max_steps) {
        check()?;
        let outcome = rounding_step(ws, state, params, stats, check)?;
        if outcome.solved {
            steps += 1;
        }
        progress(state);
    }
    Ok(())
}
