//! The far crease snap of `improve_hex` (Sec. 10): where the written
//! boundary is farther off the input than the Hausdorff target and a crease
//! left cut across is off by more, the mesh whose snap also takes that
//! crease's path end to its corner ([`snap_to_creases_reaching`]) competes,
//! ranked targets first as the candidates are. It is made on a thread of
//! its own while the usual candidates are, with the layer they are
//! expected to win with, and counts only where it is the very mesh the
//! retry after them would make: the result is the same as one after the
//! other, sooner on a second core.

use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::ScopedJoinHandle;
use std::time::Instant;

use polycube_hexex::QualityReport;
use polycube_mesh::HexMesh;
use polycube_pipeline::StageError;
use serde_json::Value;

use super::{Chosen, Outcome, Start, Times};
use crate::candidates::{GOOD_MEAN, LayerKind, min_scaled_jacobian};
use crate::crease_snapping::{CreaseSnapping, snap_to_creases_reaching};
use crate::figures::finite;
use crate::options::PadMode;

impl Start<'_> {
    /// The usual mesh ([`Start::chosen`] of `snapped`) and the far snap's
    /// part ([`Start::reach_corners`]), the far snap made ahead when it may
    /// compete and `options.far_ahead` is set.
    pub(super) fn chosen_and_far(
        &self,
        snapping: CreaseSnapping,
        snapped: Option<&HexMesh>,
        times: &mut Times,
    ) -> Result<(Chosen, FarSnap), StageError> {
        // The far snap's candidate counts only where `reach_corners` would
        // make that very mesh.
        let stop = AtomicBool::new(false);
        let not_needed = || {
            (self.cancelled)()?;
            if stop.load(Ordering::Relaxed) {
                Err(StageError::Cancelled)
            } else {
                Ok(())
            }
        };
        std::thread::scope(|scope| {
            let ahead = self.options.far_ahead && self.far_may_compete(&snapping);
            let handle = ahead.then(|| {
                let layer = self.likely_layer(snapped);
                let ahead_from = Start {
                    cancelled: &not_needed,
                    ..*self
                };
                scope.spawn(move || ahead_from.far_ahead(Some(layer)))
            });
            let ahead = Ahead {
                handle,
                stop: &stop,
            };
            let mut chosen = self.chosen(snapping, snapped, None, times)?;
            let far = self.reach_corners(&mut chosen, times, ahead)?;
            Ok((chosen, far))
        })
    }

    /// Whether the far snap may compete with the mesh of `snapping`: it
    /// left a crease cut across by more than the Hausdorff target (the
    /// written mesh's own distance decides the rest, once it is made).
    fn far_may_compete(&self, snapping: &CreaseSnapping) -> bool {
        let beyond = HAUSDORFF_TARGET * self.diagonal;
        self.options.snap_creases
            && self.options.reach_corners
            && snapping.worst_left.is_some_and(|w| w.0 > beyond)
    }

    /// The layer the usual mesh (`snapped`, else `raw`) is expected to win
    /// with: the one the options force, none where its worst hex reaches the
    /// target (the only candidate then), else the local one (rocker).
    fn likely_layer(&self, snapped: Option<&HexMesh>) -> LayerKind {
        match self.options.pad {
            PadMode::Never => LayerKind::None,
            PadMode::Always => LayerKind::Whole,
            PadMode::WhereItHelps => {
                let min = snapped.map_or(self.raw_min, min_scaled_jacobian);
                if min >= self.options.smoothing.target {
                    LayerKind::None
                } else {
                    LayerKind::Local
                }
            }
        }
    }

    /// The far snap of `raw` ([`snap_to_creases_reaching`]) and, when it
    /// moved anything and a `layer` is given, its mesh made with it and
    /// measured: what [`Start::reach_corners`] makes when the usual mesh
    /// won with `layer`, so that it can be made on the second core while
    /// the usual candidates are (improve_hex on rocker: 0.79 -> 0.65 s).
    fn far_ahead(&self, layer: Option<LayerKind>) -> FarAhead {
        let start = Instant::now();
        let mut mesh = self.raw.clone();
        let beyond = HAUSDORFF_TARGET * self.diagonal;
        let reaching = snap_to_creases_reaching(&mut mesh, self.surface, beyond);
        let snapping_s = start.elapsed().as_secs_f64();
        let mut times = Times::default();
        let built = layer.filter(|_| reaching.far_snapped).map(|layer| {
            let made = self
                .improve_snapped(Some(&mesh), Some(layer))
                .map(|outcome| {
                    let measured = self.measurement(&outcome.best.hex, &mut times);
                    (outcome, measured)
                });
            (layer, made)
        });
        FarAhead {
            reaching,
            mesh,
            built,
            snapping_s,
            report_s: times.report,
        }
    }

    /// Where `chosen`'s boundary is farther off the input than the
    /// Hausdorff target and a crease left cut across is off by more, the
    /// mesh whose snap takes that crease's path end to its corner
    /// ([`snap_to_creases_reaching`]) competes; it replaces `chosen` when
    /// [`far_is_better`]. The candidates' figures get its own either way.
    /// `ahead` is the far snap built while `chosen` was ([`Start::far_ahead`]).
    fn reach_corners(
        &self,
        chosen: &mut Chosen,
        times: &mut Times,
        ahead: Ahead,
    ) -> Result<FarSnap, StageError> {
        let mut far = FarSnap::default();
        if !(self.far_may_compete(&chosen.snapping)
            && self.measure(chosen, times).1.hausdorff_relative() > HAUSDORFF_TARGET)
        {
            return Ok(far);
        }
        let start = Instant::now();
        let ahead = match ahead.join()? {
            Some(ahead) => ahead,
            None => self.far_ahead(None),
        };
        times.improve += start.elapsed().as_secs_f64();
        times.snapping += ahead.snapping_s;
        far.tried = true;
        far.snapped = ahead.reaching.far_snapped;
        if !ahead.reaching.far_snapped {
            return Ok(far);
        }
        // The snap moves the vertices along one crease; only the layer that
        // won without it is tried with it (the quality bench's two rocker
        // rows: 2.8 s of CPU instead of 3.4, the same meshes).
        let layer = chosen.outcome.best.layer();
        let mut other = match ahead.built {
            Some((made_with, made)) if made_with == layer => {
                let (outcome, measured) = made?;
                (self.cancelled)()?;
                times.report += ahead.report_s;
                Chosen {
                    outcome,
                    snapping: ahead.reaching,
                    measured: Some(measured),
                    mean_ascent: None,
                }
            }
            _ => self.chosen(ahead.reaching, Some(&ahead.mesh), Some(layer), times)?,
        };
        let mut tried = std::mem::take(&mut chosen.outcome.tried);
        let near = &self.measure(chosen, times).1;
        let far_quality = &self.measure(&mut other, times).1;
        far.hausdorff_rel = [near.hausdorff_relative(), far_quality.hausdorff_relative()];
        let target = self.options.smoothing.target;
        let sj = &far_quality.scaled_jacobian;
        for (key, value) in [("min", sj.min), ("mean", sj.mean)] {
            tried.insert(
                format!("reaching_corners_{key}_scaled_jacobian"),
                finite(value),
            );
        }
        far.kept = match far_is_better(near, far_quality, target) {
            FarChoice::Far => true,
            FarChoice::Near => false,
            FarChoice::AfterMeanAscent => {
                // The mean ascent runs on whichever is written, so where a
                // mean below GOOD_MEAN is all that decides, they are
                // compared as they would be written (rocker at 1974 hexes:
                // the usual mesh's mean 0.910 and the far one's 0.909
                // before, 0.938 and 0.937 after).
                let start = Instant::now();
                for c in [&mut *chosen, &mut other] {
                    let section = self.raise_mean(&mut c.outcome.best)?;
                    if !section.is_null() {
                        c.measured = None;
                    }
                    c.mean_ascent = Some(section);
                }
                times.improve += start.elapsed().as_secs_f64();
                let near = &self.measure(chosen, times).1;
                let far_quality = &self.measure(&mut other, times).1;
                far_is_better(near, far_quality, target) == FarChoice::Far
            }
        };
        if far.kept {
            std::mem::swap(chosen, &mut other);
        }
        chosen.outcome.tried = tried;
        Ok(far)
    }
}

/// The Hausdorff distance of the written mesh issue 11 asks for, a fraction
/// of the bounding-box diagonal (the verdict allows twice as much).
pub const HAUSDORFF_TARGET: f64 = 0.01;

/// Whether the retry that snaps the worst crease's ends to its corners was
/// made, moved anything, was kept, and the Hausdorff distance of the
/// written mesh without and with it.
#[derive(Debug, Default)]
pub(crate) struct FarSnap {
    pub(crate) tried: bool,
    pub(crate) snapped: bool,
    pub(crate) kept: bool,
    pub(crate) hausdorff_rel: [f64; 2],
}

/// The far snap made ahead ([`Start::far_ahead`]).
struct FarAhead {
    reaching: CreaseSnapping,
    mesh: HexMesh,
    /// The layer its mesh was made with, and its outcome and measurement:
    /// `None` when the snap moved nothing or no layer was given.
    built: Option<(LayerKind, Result<Measured, StageError>)>,
    snapping_s: f64,
    report_s: f64,
}

/// An outcome with its `hex` section and quality report.
type Measured = (Outcome, (Value, QualityReport));

/// The thread making the far snap ahead, if one was started: stopped and
/// joined when dropped unjoined (the far snap was not needed).
struct Ahead<'s> {
    handle: Option<ScopedJoinHandle<'s, FarAhead>>,
    stop: &'s AtomicBool,
}

impl Ahead<'_> {
    /// The far snap, once made.
    fn join(mut self) -> Result<Option<FarAhead>, StageError> {
        match self.handle.take() {
            None => Ok(None),
            Some(handle) => handle
                .join()
                .map(Some)
                .map_err(|_| StageError::Failed("the far crease snap panicked".into())),
        }
    }
}

impl Drop for Ahead<'_> {
    fn drop(&mut self) {
        if let Some(handle) = self.handle.take() {
            self.stop.store(true, Ordering::Relaxed);
            // Joined here, its result unneeded: a thread the scope joined
            // would carry a panic of the far snap into the stage.
            let _ = handle.join();
        }
    }
}

/// What [`far_is_better`] decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FarChoice {
    /// The far snap's mesh is written.
    Far,
    /// The usual one is.
    Near,
    /// Only a mean below [`GOOD_MEAN`] decides against the far snap, and
    /// the mean ascent that follows may lift it: compare again after it.
    AfterMeanAscent,
}

/// Whether the mesh of the far snap (`far`) beats the usual one (`near`),
/// targets first as the candidates are ranked: it must bring the Hausdorff
/// distance within [`HAUSDORFF_TARGET`], which `near` misses, and reach
/// each scaled Jacobian target `near` reaches (the worst hex at `target`,
/// the mean at [`GOOD_MEAN`]); on a target `near` misses too it may lose
/// no more than [`SAME_FIGURE`]. So where both worst hexes reach the
/// target, a worst hex a little lower buys the distance (rocker at 1974
/// hexes: 0.309 and 0.94% written instead of 0.317 and 1.21%, both means
/// above GOOD_MEAN after the mean ascent); where the worst hex misses the
/// target, it does not.
/// A mesh whose distance is within the target never gets here.
fn far_is_better(near: &QualityReport, far: &QualityReport, target: f64) -> FarChoice {
    let scores = |q: &QualityReport| Scores {
        min: q.scaled_jacobian.min,
        mean: q.scaled_jacobian.mean,
        hausdorff: q.hausdorff_relative(),
    };
    far_choice(&scores(near), &scores(far), target)
}

/// The figures [`far_is_better`] compares.
#[derive(Debug, Clone, Copy)]
struct Scores {
    min: f64,
    mean: f64,
    hausdorff: f64,
}

fn far_choice(n: &Scores, f: &Scores, target: f64) -> FarChoice {
    let keeps = |near: f64, far: f64, goal: f64| {
        if near >= goal {
            far >= goal
        } else {
            far >= near - SAME_FIGURE
        }
    };
    let distance = n.hausdorff > HAUSDORFF_TARGET && f.hausdorff <= HAUSDORFF_TARGET;
    if !(distance && keeps(n.min, f.min, target)) {
        FarChoice::Near
    } else if keeps(n.mean, f.mean, GOOD_MEAN) {
        FarChoice::Far
    } else {
        // Failing `keeps` puts one of the two means below GOOD_MEAN.
        FarChoice::AfterMeanAscent
    }
}

/// A change of a scaled Jacobian figure too small to count as a loss: a
/// thousandth, the precision the quality bench prints (the same worst hex
/// reached by another smoothing path differs by 5e-10 on rocker).
const SAME_FIGURE: f64 = 1e-3;

#[cfg(test)]
mod far_snap_tests {
    use super::{FarChoice, Scores, far_choice};

    fn fig(min: f64, mean: f64, hausdorff: f64) -> Scores {
        Scores {
            min,
            mean,
            hausdorff,
        }
    }

    #[test]
    fn the_far_snap_must_meet_the_distance_and_every_target_the_usual_mesh_meets() {
        let t = 0.3;
        // Rocker at 1974 hexes after the mean ascent: both worst hexes and
        // means reach their targets, only the far one the distance.
        let (near, far) = (fig(0.317, 0.938, 0.0121), fig(0.309, 0.937, 0.0092));
        assert_eq!(far_choice(&near, &far, t), FarChoice::Far);
        // The same before it: the far mean is 0.0012 lower, below GOOD_MEAN.
        let (near, far) = (fig(0.317, 0.9106, 0.0121), fig(0.309, 0.9094, 0.0092));
        assert_eq!(far_choice(&near, &far, t), FarChoice::AfterMeanAscent);
        // A worst hex below the target where the usual one reaches it.
        let far = fig(0.29, 0.95, 0.005);
        assert_eq!(far_choice(&near, &far, t), FarChoice::Near);
        // Below the target, only the same worst hex will do.
        let (near, far) = (fig(0.25, 0.95, 0.012), fig(0.2495, 0.95, 0.009));
        assert_eq!(far_choice(&near, &far, t), FarChoice::Far);
        let far = fig(0.247, 0.95, 0.009);
        assert_eq!(far_choice(&near, &far, t), FarChoice::Near);
        // Not within the distance target, or the usual one already is.
        let (near, far) = (fig(0.5, 0.95, 0.012), fig(0.6, 0.96, 0.0101));
        assert_eq!(far_choice(&near, &far, t), FarChoice::Near);
        let (near, far) = (fig(0.5, 0.95, 0.009), fig(0.6, 0.96, 0.005));
        assert_eq!(far_choice(&near, &far, t), FarChoice::Near);
    }
}
