//! Plugin: plain-rounding quantization, the naive alternative to the
//! built-in greedy mixed-integer rounding (Sec. 8). Every plane coordinate
//! and transition translation goes to the integer nearest its stage II
//! value at the same scale, all at once: no re-solve between roundings and
//! no order constraints. Then one solve places the interior.
//!
//! Where a part is thinner than about one grid unit its two planes may
//! round onto one, so at coarse scales parts collapse (the paper's Sec. 10
//! chair): on `chair.mesh` at `scale=0.5` this plugin leaves 2 of the 20
//! patches collapsed and a domain of 2 hexes, where `greedy-mip` keeps every
//! patch and 48 hexes.
//!
//! Exports one `quantize` stage named "plain-rounding" taking `scale`,
//! `edge_length` or `hexes` like the built-in.
//!
//! This crate is the example to copy for a plugin of your own: a
//! [`Stage`] implementation (its [`Stage::info`], declared
//! [`Stage::parameters`] and [`Stage::run`]), exported with
//! [`polycube_plugin_abi::export_plugin!`]. The rounding is the plugin's
//! ([`round_all_at_once`]); everything around it (rebuilding stage II's
//! problem, the scale, the final solve, the report) is polycube-quantize's
//! public building blocks.

use polycube_pipeline::{
    Origin, ParamSpec, Params, PipelineState, RunContext, Stage, StageError, StageInfo, StageKind,
    check_params,
};
use polycube_quantize::fixed_solve::FixedSolve;
use polycube_quantize::greedy_rounding::RoundingStats;
use polycube_quantize::scale::SCALE_PARAMETERS;
use polycube_quantize::variable_block::VariableBlock;
use polycube_quantize::{Outcome, Prepared, apply, prepare_cached, quantize_with, report};

/// The stage's name.
pub const NAME: &str = "plain-rounding";

polycube_plugin_abi::export_plugin!(stages);

/// The stages this plugin exports.
pub fn stages() -> Vec<Box<dyn Stage>> {
    vec![Box::new(PlainRounding)]
}

/// The `quantize` stage "plain-rounding".
pub struct PlainRounding;

impl Stage for PlainRounding {
    fn info(&self) -> StageInfo {
        StageInfo {
            kind: StageKind::Quantize,
            name: NAME.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            // The host replaces this with the library's path when it loads it.
            origin: Origin::Plugin(env!("CARGO_PKG_NAME").into()),
        }
    }

    fn parameters(&self) -> Option<&'static [ParamSpec]> {
        Some(&SCALE_PARAMETERS)
    }

    fn run(
        &self,
        state: &PipelineState,
        params: &Params,
        ctx: &mut RunContext,
    ) -> Result<PipelineState, StageError> {
        // The host's runner checks too, but only for stages it can ask:
        // across the ABI the plugin refuses unknown names itself.
        check_params(self, params)?;
        ctx.progress(Some(0.0), "preparing quantization");
        // The context lives as long as the host's cache for this mesh, so
        // re-running at another scale skips rebuilding stage II's system.
        let (prepared, cached) = prepare_cached(state, ctx)?;
        ctx.check_cancelled()?;
        let outcome = plain_quantize(&prepared, state, params, &|| ctx.check_cancelled())?;
        let section = report(NAME, false, &prepared, &outcome, cached);
        ctx.progress(Some(1.0), "rounded");
        Ok(apply(state, section, outcome))
    }
}

/// Quantizes `prepared` by plain rounding at the scale `params` ask for.
pub fn plain_quantize(
    prepared: &Prepared,
    state: &PipelineState,
    params: &Params,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Outcome, StageError> {
    let round = |unit: f64, start: [f64; 3]| {
        round_all_at_once(&prepared.block, unit, start, &prepared.integral)
    };
    quantize_with(prepared, state, params, &round, cancelled)
}

/// Plain rounding: every integral variable to the integer nearest its
/// stage II value (in the default gauge) at once, no re-solve between and
/// no order constraints.
pub fn round_all_at_once<'a>(
    block: &'a VariableBlock,
    unit: f64,
    default_gauge: [f64; 3],
    integral: &[bool],
) -> Result<(FixedSolve<'a>, RoundingStats), StageError> {
    let mut solve = FixedSolve::new(block, unit, default_gauge);
    let g = solve.values();
    let mut stats = RoundingStats::default();
    let mut fixed = 0;
    for j in (0..block.len()).filter(|&j| integral[j]) {
        stats.max_jump = stats.max_jump.max((g[j] - g[j].round()).abs());
        solve.fix(j, g[j].round())?;
        fixed += 1;
    }
    stats.fixed_per_round.push(fixed);
    Ok((solve, stats))
}
