//! Whether stage II's labels are realizable, and what to do when they are
//! not (Sec. 10, "Alignment Validity": no condition on a labelling is known
//! to be sufficient, so the map itself is the test).
//!
//! The hard-aligned map of a realizable labelling may still invert some
//! tets (the Poisson objective does not penalize inversion), but the
//! injectivity repair can remove them: the planes leave room. When the
//! labelling is not realizable, some tets stay inverted whatever the repair
//! does. So after [`align`], a trial of the repair (the same foldover-free
//! optimization the `repair` stage runs after quantization, bounded, and
//! stopped once nothing is inverted) decides:
//!
//! 1. the labels of the input (stage I's), checked against the polycube
//!    conditions and repaired ([`crate::label_repair`]);
//! 2. if tets stay inverted, the extrinsic labelling (each facet the axis
//!    closest to its input normal, identity field: Gregson et al. 2011)
//!    through the same checks, as a last resort that the report names;
//! 3. the better of the two: realizable first, then fewer tets left
//!    inverted, then the first.
//!
//! When neither passes, each is tried once more with the border runs that
//! turn back just before a corner removed (the clean-up's
//! [`crate::cleanup::remove_end_reversals`]), and those attempts compete
//! too. Only then: a run like that is usually harmless (the map shortens
//! it), so labels that pass keep theirs and no second trial is spent;
//! where it is not, at a web running into a boss on a remeshed part, it is
//! what leaves the tets inverted (rocker-50k refilled by TetGen at 73K
//! tets: the extrinsic labels leave 10, without their two runs none).
//!
//! The trial's map is not kept: quantization re-solves the map from the
//! aligned system anyway, and the `repair` stage repairs that one.

use std::time::Instant;

use polycube_pipeline::{Axis, PipelineState, StageError, StageKind};
use polycube_repair::foldover_free::{Extension, UntangleOptions};

use crate::stage::{HardAlignOptions, HardAlignResult, Stage2Input, align, stage2_input};

/// Inverted tets beyond this fraction of all tets are not tried: a map that
/// far off is no polycube map, and the trial would take long to say so.
pub const TRIAL_LIMIT_FRACTION: f64 = 0.02;

/// L-BFGS iterations one trial runs, unless it is near injective then
/// ([`TRIAL_EXTENSION_FRACTION`]). Trials that end injective on the shared
/// and CAD models (small and 50K) take 20-60, rocker-50k's 358; those that
/// do not stall after 300-1200, at 7-40 ms an iteration. Five times what
/// most successes take keeps a failure's cost to a few seconds.
pub const TRIAL_ITERATIONS: usize = 300;

/// A trial that, at [`TRIAL_ITERATIONS`], has at most this fraction of its
/// inverted tets left goes on for as many iterations again, the patience
/// still ending it if it stalls. Measured at 300 iterations: rocker-50k
/// has 2 of 103 left and ends injective at 358, so its labels are
/// realizable and no fallback is built; mug-50k has 2 of 153 left and
/// stalls at 356 (the fallback is built as before); the other trials that
/// end unrealizable (block, pipe_tee, block-50k, flange-50k) still have
/// 21-42% of theirs and stop at the first value of eps past 300 (300-301
/// iterations), as before.
pub const TRIAL_EXTENSION_FRACTION: f64 = 0.05;

/// A trial with at most this many tets left at [`TRIAL_ITERATIONS`] goes
/// on too, however few it began with: TetGen's refill of the shared sphere
/// at 11K tets has 1 of 5 left at 306 iterations (20%, beyond the
/// fraction), and the repair of the same map is injective.
pub const TRIAL_EXTENSION_FEW: usize = 2;

/// Values of eps in a row without fewer inverted tets after which a trial
/// gives up, as the repair stage's own: an unrealizable labelling stalls,
/// but a realizable one can also wait long on its last tets. TetGen's
/// refill of l_bracket-50k (80K tets) kept 1 tet inverted for more than 20
/// values and was injective at 328 iterations, its intrinsic labels kept.
/// Trials that end unrealizable mostly stop at the iteration cap: on the
/// shared and cad models none stops here (block's, which a patience of 20
/// ended at 299 iterations, now reaches the cap at 307).
pub const TRIAL_PATIENCE: usize = 50;

/// What became of the labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelSource {
    /// The labels stage I (or the `rounding` plugin) gave.
    Input,
    /// The extrinsic fallback: the axis closest to each input normal.
    Extrinsic,
}

impl LabelSource {
    /// Name for the report.
    pub fn name(self) -> &'static str {
        match self {
            LabelSource::Input => "input",
            LabelSource::Extrinsic => "extrinsic",
        }
    }
}

/// One trial of the repair on a stage II map.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Tets inverted in the hard-aligned map.
    pub inverted_before: usize,
    /// Tets inverted after the trial (the same when it was not run).
    pub inverted_after: usize,
    /// Whether the repair ran (it does not when nothing is inverted or far
    /// too much is).
    pub ran: bool,
    /// Why it stopped.
    pub stop: String,
    /// L-BFGS iterations it ran.
    pub iterations: usize,
    /// Seconds.
    pub seconds: f64,
}

impl Trial {
    /// No tet is left inverted.
    pub fn realizable(&self) -> bool {
        self.inverted_after == 0
    }

    /// Realizable first, then fewer tets left inverted.
    fn better_than(&self, other: &Trial) -> bool {
        (self.realizable(), std::cmp::Reverse(self.inverted_after))
            > (other.realizable(), std::cmp::Reverse(other.inverted_after))
    }
}

/// Border runs removed from a labelling before its second trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EndReversals {
    /// Runs removed.
    pub runs: usize,
    /// Facets relabelled.
    pub facets: usize,
}

/// One labelling tried.
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    /// Where the labels came from.
    pub labels: LabelSource,
    /// The border runs removed from them first (`None`: as they came).
    pub end_reversals: Option<EndReversals>,
    /// The trial of their map.
    pub trial: Trial,
}

impl Attempt {
    fn to_json(&self) -> serde_json::Value {
        let t = &self.trial;
        serde_json::json!({
            "labels": self.labels.name(),
            "end_reversals": self.end_reversals.map(|e| serde_json::json!({
                "runs": e.runs,
                "facets": e.facets,
            })),
            "inverted": t.inverted_before,
            "inverted_after_trial": t.inverted_after,
            "trial_ran": t.ran,
            "trial_stop": t.stop,
            "trial_iterations": t.iterations,
            "trial_s": t.seconds,
        })
    }
}

/// What [`align_realizably`] tried and chose.
#[derive(Debug, Clone, PartialEq)]
pub struct Realizability {
    /// The labels kept.
    pub chosen: LabelSource,
    /// Whether the kept labels are the ones with their end runs removed.
    pub end_reversals_removed: bool,
    /// Whether the kept labels passed the trial.
    pub realizable: bool,
    /// Each attempt in order.
    pub attempts: Vec<Attempt>,
}

impl Realizability {
    /// The `alignment.realizability` report section.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "labels": self.chosen.name(),
            "fallback": self.chosen != LabelSource::Input,
            "end_reversals_removed": self.end_reversals_removed,
            "realizable": self.realizable,
            "attempts": self.attempts.iter().map(Attempt::to_json).collect::<Vec<_>>(),
        })
    }
}

/// Tries the repair on `result`'s map (see the module comment).
pub fn trial_repair(
    state: &PipelineState,
    result: &HardAlignResult,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Trial, StageError> {
    let tets = state.mesh.mesh().tet_count();
    let inverted = result.inverted_tets;
    let inside_out = !(state
        .cut
        .as_deref()
        .is_some_and(|c| c.chart.mapped_volume(&result.map) > 0.0));
    if inside_out {
        return Ok(Trial {
            inverted_before: inverted,
            inverted_after: inverted.max(1),
            ran: false,
            stop: "the map turns the solid inside out".into(),
            iterations: 0,
            seconds: 0.0,
        });
    }
    if inverted == 0 || inverted as f64 > TRIAL_LIMIT_FRACTION * tets as f64 {
        return Ok(Trial {
            inverted_before: inverted,
            inverted_after: inverted,
            ran: false,
            iterations: 0,
            stop: if inverted == 0 {
                "none inverted"
            } else {
                "too many inverted to try"
            }
            .into(),
            seconds: 0.0,
        });
    }
    let start = Instant::now();
    let mut trial = state.clone();
    trial.labels = Some(result.labels.iter().map(|&l| Some(l)).collect());
    trial.transitions = Some(result.transitions.clone());
    trial.map = Some(result.map.clone());
    trial.map_stage = Some(StageKind::HardAlign);
    let options = UntangleOptions {
        max_iterations: 2 * TRIAL_ITERATIONS,
        stop_when_injective: true,
        patience: TRIAL_PATIENCE,
        extension: Some(Extension {
            after: TRIAL_ITERATIONS,
            fraction: TRIAL_EXTENSION_FRACTION,
            few: TRIAL_EXTENSION_FEW,
        }),
        ..UntangleOptions::default()
    };
    let outcome = match polycube_repair::repair(&trial, &options, cancelled, &|_| {}) {
        Ok(o) => o,
        Err(StageError::Cancelled) => return Err(StageError::Cancelled),
        // A map the repair refuses (turned inside out) is not realizable either.
        Err(e) => {
            return Ok(Trial {
                inverted_before: inverted,
                inverted_after: inverted.max(1),
                ran: true,
                stop: e.to_string(),
                iterations: 0,
                seconds: start.elapsed().as_secs_f64(),
            });
        }
    };
    Ok(Trial {
        inverted_before: inverted,
        inverted_after: outcome.inverted_after,
        ran: true,
        stop: outcome.result.stop.name().into(),
        iterations: outcome.result.after.iterations,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The extrinsic labelling of `state`'s mesh: every boundary facet the axis
/// closest to its input normal, the identity field, the input positions.
pub fn extrinsic_input(
    state: &PipelineState,
) -> Option<(Vec<Axis>, Vec<[f64; 4]>, Vec<polycube_mesh::Vec3>)> {
    let mesh = state.mesh.mesh();
    let cut = state.cut.as_deref()?;
    let labels = mesh
        .conn()
        .boundary
        .iter()
        .map(|b| Axis::closest(&b.normal))
        .collect();
    Some((
        labels,
        vec![[1.0, 0.0, 0.0, 0.0]; mesh.tet_count()],
        cut.chart.identity_map(mesh.positions()),
    ))
}

/// Stage II with the realizability check and the fallback of the module
/// comment.
pub fn align_realizably(
    state: &PipelineState,
    options: &HardAlignOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<HardAlignResult, StageError> {
    let (labels, quaternions, map) = stage2_input(state)?;
    let input = Stage2Input {
        labels: &labels,
        quaternions,
        map,
    };
    let first = align(state, input, options, cancelled)?;
    if !options.trial_repair {
        return Ok(first);
    }
    let mut tried = Tried::default();
    tried.add(state, first, LabelSource::Input, None, cancelled)?;
    let extrinsic = if !tried.realizable() && options.fallback_extrinsic {
        extrinsic_input(state)
    } else {
        None
    };
    // The extrinsic frame is the world's: re-solving a smooth field for its
    // labels would make it intrinsic again.
    let fallback_options = HardAlignOptions {
        resolve_field: false,
        ..*options
    };
    let extrinsic_input = extrinsic
        .as_ref()
        .map(|(labels, field, positions)| Stage2Input {
            labels,
            quaternions: field,
            map: positions,
        });
    if let Some(input) = extrinsic_input {
        cancelled()?;
        let mut other = align(state, input, &fallback_options, cancelled)?;
        other.quaternions = Some(input.quaternions.to_vec());
        tried.add(state, other, LabelSource::Extrinsic, None, cancelled)?;
    }
    // Only labels that failed, and only while none passed: the runs cost a
    // second trial, and labels that pass keep theirs. A map too far off to
    // be tried is not a matter of a few facets at corners. The attempts
    // added here are not retried again (the range is taken once).
    for i in 0..tried.attempts.len() {
        if tried.realizable() {
            break;
        }
        if !tried.attempts[i].trial.ran {
            continue;
        }
        let source = tried.attempts[i].labels;
        let (input, options) = match (source, extrinsic_input) {
            (LabelSource::Input, _) => (input, options),
            (LabelSource::Extrinsic, Some(e)) => (e, &fallback_options),
            (LabelSource::Extrinsic, None) => continue,
        };
        if let Some((retouched, runs)) =
            without_end_reversals(state, &tried.results[i], &input, options, cancelled)?
        {
            tried.add(state, retouched, source, Some(runs), cancelled)?;
        }
    }
    Ok(tried.into_best())
}

/// The labellings tried so far, each with its stage II result.
#[derive(Default)]
struct Tried {
    attempts: Vec<Attempt>,
    results: Vec<HardAlignResult>,
}

impl Tried {
    fn add(
        &mut self,
        state: &PipelineState,
        result: HardAlignResult,
        labels: LabelSource,
        end_reversals: Option<EndReversals>,
        cancelled: &dyn Fn() -> Result<(), StageError>,
    ) -> Result<(), StageError> {
        let trial = trial_repair(state, &result, cancelled)?;
        self.attempts.push(Attempt {
            labels,
            end_reversals,
            trial,
        });
        self.results.push(result);
        Ok(())
    }

    fn realizable(&self) -> bool {
        self.attempts.iter().any(|a| a.trial.realizable())
    }

    /// The best result (realizable first, then fewer tets left inverted,
    /// then the earliest), with the report of every attempt.
    fn into_best(mut self) -> HardAlignResult {
        let mut kept = 0;
        for (i, a) in self.attempts.iter().enumerate() {
            if a.trial.better_than(&self.attempts[kept].trial) {
                kept = i;
            }
        }
        let chosen = &self.attempts[kept];
        let realizability = Realizability {
            chosen: chosen.labels,
            end_reversals_removed: chosen.end_reversals.is_some(),
            realizable: chosen.trial.realizable(),
            attempts: self.attempts,
        };
        let mut best = self.results.swap_remove(kept);
        best.realizability = Some(realizability);
        best
    }
}

/// `result`'s labels (aligned from `input`) with the border runs that turn
/// back just before a corner removed
/// ([`crate::cleanup::remove_end_reversals`]), aligned again; `None` when
/// they have no such run.
fn without_end_reversals(
    state: &PipelineState,
    result: &HardAlignResult,
    input: &Stage2Input,
    options: &HardAlignOptions,
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<Option<(HardAlignResult, EndReversals)>, StageError> {
    let Some(cut) = state.cut.as_deref() else {
        return Ok(None);
    };
    let mesh = state.mesh.mesh();
    let rotations = &result.rounded.rotations;
    let graph = crate::seams::BoundaryGraph::build(mesh, Some(cut), rotations)?;
    let (labels, runs, facets) = crate::cleanup::remove_end_reversals(
        mesh,
        cut,
        &graph,
        rotations,
        &result.labels,
        input.map,
    );
    if facets == 0 {
        return Ok(None);
    }
    cancelled()?;
    let retouched = Stage2Input {
        labels: &labels,
        quaternions: result.quaternions.as_deref().unwrap_or(input.quaternions),
        map: input.map,
    };
    // The clean-up ran on these labels already, and its rules would take
    // the moved corners back.
    let retouched_options = HardAlignOptions {
        cleanup: false,
        ..*options
    };
    let mut other = align(state, retouched, &retouched_options, cancelled)?;
    if other.quaternions.is_none() {
        other.quaternions = result.quaternions.clone();
    }
    Ok(Some((other, EndReversals { runs, facets })))
}
