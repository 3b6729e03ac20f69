//! The built-in `quantize` stage, [`GreedyMip`] (Sec. 8), and the pieces
//! every quantization shares: rebuilding stage II's problem once per
//! state ([`prepare`], cached between runs on one mesh), rounding at a
//! scale ([`quantize`]) and writing the result ([`apply`]).

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};

use polycube_hard_align::VariableKind;
use polycube_hard_align::validation::inverted_tets;
use polycube_pipeline::{
    ParamSpec, ParamType, Params, PipelineState, RunContext, Stage, StageError, StageInfo,
    StageKind, check_params,
};

use crate::aligned_problem::{AlignedProblem, domain_volume, rebuild};
use crate::fixed_solve::{FixedSolve, canonical_gauge};
use crate::greedy_rounding::{RoundingStats, greedy_round};
use crate::order_constraints::{OrderConstraints, order_constraints};
use crate::quantized_map::{QuantizedMap, quantized_map};
use crate::scale::{SCALE_PARAMETERS, Scale, choose_scale};
use crate::variable_block::VariableBlock;

/// Everything about a state's stage II problem that does not depend on the scale.
#[derive(Debug)]
pub struct Prepared {
    /// The rebuilt, factored problem.
    pub problem: AlignedProblem,
    /// Its variable block.
    pub block: VariableBlock,
    /// The facing-wall constraints.
    pub order: OrderConstraints,
    /// Which variables must become integers: planes, edge lines,
    /// translations, and whatever else a plane, translation or wall uses.
    pub integral: Vec<bool>,
    /// Volume of stage II's domain (model units cubed).
    pub volume: f64,
    /// Inverted tets of stage II's map.
    pub inverted_before: usize,
    /// Seconds rebuilding, computing the block and finding the walls.
    pub seconds: [f64; 3],
    /// Stage II's distance between each pair of facing walls (model units),
    /// ascending: how thin the thinnest parts are.
    pub wall_gaps: Vec<f64>,
}

/// Rebuilds and analyses the stage II problem of `state`.
pub fn prepare(
    state: &PipelineState,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Prepared, StageError> {
    let mesh = state.mesh.mesh();
    let t = Instant::now();
    let problem = rebuild(state)?;
    let t_rebuild = t.elapsed().as_secs_f64();
    cancelled()?;
    let t = Instant::now();
    let block = VariableBlock::new(&problem, cancelled)?;
    let t_block = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let cut = state.cut.as_deref().expect("rebuild checked the cut");
    let order = order_constraints(&problem, mesh, cut);
    let mut integral: Vec<bool> = problem
        .system
        .variables()
        .iter()
        .map(|v| !matches!(v.kind, VariableKind::Derived))
        .collect();
    let used = problem
        .system
        .patch_planes()
        .iter()
        .chain(problem.system.translation_expressions())
        .flatten()
        .map(|t| t.0)
        .chain(order.wall_variables.iter().copied());
    for j in used {
        integral[j] = true;
    }
    let t_order = t.elapsed().as_secs_f64();
    let volume = domain_volume(state, &problem.map);
    let inverted_before = inverted_tets(mesh, cut, &problem.map);
    let locals = problem.system.free_coordinates();
    let mut wall_gaps: Vec<f64> = order
        .constraints
        .iter()
        .map(|c| {
            c.terms
                .iter()
                .map(|&(j, a)| a * problem.solution[locals + j])
                .sum()
        })
        .collect();
    wall_gaps.sort_by(f64::total_cmp);
    Ok(Prepared {
        wall_gaps,
        problem,
        block,
        order,
        integral,
        volume,
        inverted_before,
        seconds: [t_rebuild, t_block, t_order],
    })
}

/// A quantization at one scale.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The map and transitions in grid units, with their figures.
    pub quantized: QuantizedMap,
    /// The scale used.
    pub scale: Scale,
    /// What the rounding did.
    pub stats: RoundingStats,
    /// The final global translation (grid units).
    pub gauge: [f64; 3],
    /// Seconds rounding and in the final solve.
    pub seconds: [f64; 2],
}

/// A way to round the problem of a [`Prepared`] (`'p`): given the grid
/// unit and the canonical gauge, fixes every integral variable
/// ([`Prepared::integral`]) and says what it did. [`quantize`] passes
/// greedy rounding; a plugin passes its own to [`quantize_with`].
pub type Rounding<'p, 'r> =
    dyn Fn(f64, [f64; 3]) -> Result<(FixedSolve<'p>, RoundingStats), StageError> + 'r;

/// Quantizes `prepared` at the scale `params` ask for by greedy rounding;
/// `keep_order` adds the order constraints.
pub fn quantize(
    prepared: &Prepared,
    state: &PipelineState,
    params: &Params,
    keep_order: bool,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Outcome, StageError> {
    let constraints = if keep_order {
        &prepared.order.constraints[..]
    } else {
        &[]
    };
    let greedy = |unit: f64, start: [f64; 3]| {
        greedy_round(
            &prepared.block,
            unit,
            start,
            &prepared.integral,
            constraints,
            cancelled,
        )
    };
    quantize_with(prepared, state, params, &greedy, cancelled)
}

/// Quantizes `prepared` at the scale `params` ask for with `round`, then
/// places the interior by one solve.
pub fn quantize_with<'p>(
    prepared: &'p Prepared,
    state: &PipelineState,
    params: &Params,
    round: &Rounding<'p, '_>,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Outcome, StageError> {
    let scale = choose_scale(params, prepared.volume, &prepared.wall_gaps)?;
    let unit = scale.unit;
    let t = Instant::now();
    let start = canonical_gauge(&prepared.block, unit);
    let (solve, stats) = round(unit, start)?;
    let t_round = t.elapsed().as_secs_f64();
    cancelled()?;
    let t = Instant::now();
    let cut = state.cut.as_deref().expect("prepare checked the cut");
    let quantized = quantized_map(&prepared.problem, &solve, unit, state.mesh.mesh(), cut)?;
    let gauge = solve.gauge();
    Ok(Outcome {
        quantized,
        scale,
        stats,
        gauge,
        seconds: [t_round, t.elapsed().as_secs_f64()],
    })
}

/// The `quantization` report section; `constrained` when the rounding kept
/// the order constraints.
pub fn report(
    name: &str,
    constrained: bool,
    prepared: &Prepared,
    outcome: &Outcome,
    cached: bool,
) -> Value {
    let q = &outcome.quantized;
    let s = &outcome.stats;
    let rounds = s.fixed_per_round.len();
    json!({
        "method": name,
        "scale": outcome.scale.unit,
        "scale_from": outcome.scale.source.name(),
        "target_hexes": outcome.scale.target_hexes,
        "hexes_expected": q.volume,
        "stage2_volume": prepared.volume,
        "collapsed_patches": q.collapsed_patches(),
        "patches": q.patch_areas.len(),
        "smallest_patch_area": q.patch_areas.iter().copied().fold(f64::INFINITY, f64::min),
        "variables": prepared.block.len(),
        "integral_variables": prepared.integral.iter().filter(|&&x| x).count(),
        "free_coordinates": prepared.problem.system.free_coordinates(),
        "rounds": rounds,
        "fixed_per_round": s.fixed_per_round,
        "max_fixed_per_round": s.fixed_per_round.iter().copied().max().unwrap_or(0),
        "max_jump": s.max_jump,
        "pushed_by_order": s.pushed,
        "order_constraints": if constrained { prepared.order.constraints.len() } else { 0 },
        "walls": prepared.order.walls,
        "thinnest_walls": prepared.wall_gaps.iter().take(5).collect::<Vec<_>>(),
        "order_conflicts": s.conflicts,
        "inverted_tets_before": prepared.inverted_before,
        "inverted_tets": q.inverted_tets,
        "snapped": q.snapped,
        "gauge": outcome.gauge,
        "gauge_free": prepared.block.gauge_free,
        "map_source": prepared.problem.map_source.name(),
        "cached": cached,
        "time_s": {
            "rebuild": if cached { 0.0 } else { prepared.seconds[0] },
            "variable_block": if cached { 0.0 } else { prepared.seconds[1] },
            "walls": if cached { 0.0 } else { prepared.seconds[2] },
            "rounding": outcome.seconds[0],
            "final_solve": outcome.seconds[1],
            "total": outcome.seconds[0] + outcome.seconds[1]
                + if cached { 0.0 } else { prepared.seconds.iter().sum::<f64>() },
        },
    })
}

/// `state` with the quantized map, transitions and report section.
pub fn apply(state: &PipelineState, report: Value, outcome: Outcome) -> PipelineState {
    let mut next = state.clone();
    next.map = Some(outcome.quantized.map);
    next.map_stage = Some(StageKind::Quantize);
    next.transitions = Some(outcome.quantized.transitions);
    next.report.insert("quantization".into(), report);
    next
}

/// What identifies the stage II problem of a state: the mesh object, the
/// cut's content (a plugin decodes a new cut object per call) and
/// everything stage II decided.
fn problem_key(state: &PipelineState) -> (usize, u64) {
    let mut h = DefaultHasher::new();
    if let Some(cut) = state.cut.as_deref() {
        cut.cut_facets.hash(&mut h);
        cut.sides.hash(&mut h);
        cut.patch_of.hash(&mut h);
        cut.chart.vertex_origin.hash(&mut h);
    }
    if let Some(labels) = &state.labels {
        for l in labels {
            l.map(|a| a.index()).hash(&mut h);
        }
    }
    if let Some(q) = &state.quaternions {
        for x in q.iter().flatten() {
            x.to_bits().hash(&mut h);
        }
    }
    if let Some(t) = &state.transitions {
        for x in t {
            x.rotation.index().hash(&mut h);
        }
    }
    (Arc::as_ptr(&state.mesh) as usize, h.finish())
}

/// The cache entry: a prepared problem and what it was prepared for.
struct Cached {
    key: (usize, u64),
    prepared: Arc<Prepared>,
}

/// The prepared problem of `state`, from `ctx`'s cache when it was made
/// for the same mesh, cut, labels, field and rotations; the flag says so.
/// A cached problem keeps stage II's own map choices even when the state no
/// longer holds that map (a re-run after a first quantization).
pub fn prepare_cached(
    state: &PipelineState,
    ctx: &mut RunContext,
) -> Result<(Arc<Prepared>, bool), StageError> {
    let key = problem_key(state);
    if let Some(c) = ctx.cache.as_ref().and_then(|c| c.downcast_ref::<Cached>())
        && c.key == key
    {
        return Ok((c.prepared.clone(), true));
    }
    ctx.progress(None, "rebuilding and factoring stage II's system");
    let prepared = Arc::new(prepare(state, &|| ctx.check_cancelled())?);
    *ctx.cache = Some(Box::new(Cached {
        key,
        prepared: prepared.clone(),
    }));
    Ok((prepared, false))
}

/// The built-in quantization: greedy mixed-integer rounding (Bommes et
/// al. 2010) of every plane coordinate and translation, with facing planes
/// kept one unit apart so no part collapses.
///
/// Parameters (at most one of the first three; default: about
/// [`crate::scale::DEFAULT_HEXES`] hexes):
/// - `scale`: the grid unit in model units;
/// - `edge_length`: the target hex edge length (the same thing, by name);
/// - `hexes`: the target hex count, from the polycube's volume;
/// - `keep_order` (`true` | `false`, default `true`): the order constraints.
pub struct GreedyMip;

/// The name of [`GreedyMip`].
pub const GREEDY_MIP: &str = "greedy-mip";

/// The parameters of [`GreedyMip`]: the scale's, and `keep_order`.
pub const GREEDY_MIP_PARAMETERS: [ParamSpec; 4] = [
    SCALE_PARAMETERS[0],
    SCALE_PARAMETERS[1],
    SCALE_PARAMETERS[2],
    ParamSpec::new(
        "keep_order",
        ParamType::Bool,
        "true",
        "keep facing planes and polycube edges at least one unit apart",
    ),
];

impl Stage for GreedyMip {
    fn info(&self) -> StageInfo {
        StageInfo::builtin(StageKind::Quantize, GREEDY_MIP, env!("CARGO_PKG_VERSION"))
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&GREEDY_MIP_PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        check_params(self, params)?;
        let keep_order = params.bool("keep_order", true)?;
        ctx.progress(Some(0.0), "preparing quantization");
        let (prepared, cached) = prepare_cached(state, ctx)?;
        ctx.progress(Some(0.3), "greedy rounding");
        let outcome = quantize(&prepared, state, params, keep_order, &|| {
            ctx.check_cancelled()
        })?;
        let section = report(GREEDY_MIP, keep_order, &prepared, &outcome, cached);
        ctx.progress(Some(1.0), "quantized");
        Ok(apply(state, section, outcome))
    }
}
