//! One vertex's step in the ascents of [`crate::worst_hex`] (Sec. 10): the
//! direction of steepest ascent of its objective within its freedom, then a
//! halving line search for the first position that keeps every rule.

use polycube_hexex::quality_report::hex_volume;
use polycube_mesh::quality::{
    HEX_CORNER_NEIGHBORS, scaled_jacobian_away_from, scaled_jacobian_moving,
};
use polycube_mesh::{HexMesh, Vec3};

use crate::scaled_jacobian_gradient::scaled_jacobian_gradient;
use crate::smoothing::{corners, local_length};
use crate::surface::SurfaceQuery;
use crate::vertex_freedom::{Freedom, Hints};
use crate::worst_hex::Objective;

/// Sharpness of the soft minimum: with scaled Jacobians in [-1, 1], 30
/// weights a hex 0.1 above the worst by e^-3, so the direction follows
/// the worst hex and its close rivals together instead of zig-zagging between them.
const SHARPNESS: f64 = 30.0;

/// Change of a scaled Jacobian that is rounding, not a move: a hex whose
/// worst frame does not contain the vertex keeps its value to about 1e-15.
pub(crate) const ROUNDING: f64 = 1e-12;

/// How far, in local edge lengths, a boundary vertex may slide from where
/// the ascent found it: the surface is followed to rounding, but a vertex
/// that wandered far could carry the hex boundary over a rounded edge
/// gentler than the feature angle and cut it.
const BOUNDARY_REACH: f64 = 1.0;

/// Line-search halvings from the first step of 0.3 local edge lengths.
const HALVINGS: usize = 10;

/// Per hex of `around`, the scaled Jacobian of the frames its vertex at `x`
/// does not move ([`scaled_jacobian_away_from`]).
pub(crate) fn frames_away(hex: &HexMesh, around: &[(usize, usize)], x: &Vec3) -> Vec<f64> {
    (around.iter())
        .map(|&(h, k)| scaled_jacobian_away_from(&corners(hex, h, k, x), k))
        .collect()
}

/// One vertex's ascent step.
pub(crate) struct Mover<'a, 'q> {
    pub(crate) hex: &'a HexMesh,
    pub(crate) around: &'a [(usize, usize)],
    pub(crate) query: Option<&'a SurfaceQuery<'q>>,
    /// No edge at the vertex may end shorter than this unless it already
    /// is, and then it may not get shorter ([`SHORTEST_EDGE`]).
    pub(crate) shortest: f64,
    pub(crate) freedom: Freedom,
    pub(crate) below: f64,
    /// Where the vertex was before the ascent.
    pub(crate) start: Vec3,
    /// Per hex around, the frames the vertex does not move
    /// ([`scaled_jacobian_away_from`]): each trial position measures only
    /// the five that move with it.
    pub(crate) away: Vec<f64>,
    pub(crate) objective: Objective,
    /// The mesh's volume, the input's and the error allowed (the mean
    /// ascent with a [`VolumeGuard`]).
    pub(crate) volume: Option<(f64, f64, f64)>,
    /// The smallest scaled Jacobian of the mesh when the ascent started: no
    /// move takes a hex below it, not even by rounding.
    pub(crate) floor: f64,
    /// The halvings of the vertex's last kept move in this ascent: the line
    /// search starts [`STEP_GROWTH`] halvings before.
    pub(crate) last_halvings: Option<usize>,
}

/// How many halvings before its last kept one a vertex's line search
/// starts: a vertex moves by about the same step from one round to the
/// next, and halving from 0.3 edge lengths every time took six
/// measurements of the hexes around per line search (sphere, mug-50k). The
/// steps tried are the same (0.3 edge lengths halved) and a first step kept
/// is doubled back, so where the steps that would be kept are one run from
/// the shortest up, the step kept is the one a search from 0.3 keeps.
const STEP_GROWTH: usize = 2;

impl Mover<'_, '_> {
    /// The scaled Jacobians of the hexes around with the vertex at `x`.
    fn jacobians(&self, x: &Vec3) -> Vec<f64> {
        self.around
            .iter()
            .zip(&self.away)
            .map(|(&(h, k), &away)| scaled_jacobian_moving(&corners(self.hex, h, k, x), k, away))
            .collect()
    }

    /// How much the hexes around change their volume with the vertex moved
    /// from `x` to `y`.
    fn volume_change(&self, x: &Vec3, y: &Vec3) -> f64 {
        (self.around.iter())
            .map(|&(h, k)| {
                hex_volume(&corners(self.hex, h, k, y)) - hex_volume(&corners(self.hex, h, k, x))
            })
            .sum()
    }

    /// Whether every edge at the vertex, moved from `x` to `y`, is at
    /// least [`Mover::shortest`] long or no shorter than it was.
    fn edges_kept(&self, x: &Vec3, y: &Vec3) -> bool {
        self.around.iter().all(|&(h, k)| {
            HEX_CORNER_NEIGHBORS[k].iter().all(|&n| {
                let p = self.hex.positions[self.hex.hexes[h][n]];
                let (before, after) = ((p - x).norm(), (p - y).norm());
                after >= self.shortest || after >= before
            })
        })
    }

    /// The projection of `y` to where the vertex may be, or `None` where
    /// it may not go (another sheet of the surface, too near a crease or a
    /// corner, off the crease it follows).
    fn admit(&self, x: &Vec3, y: Vec3, line: &Line, hints: &mut Hints) -> Option<Vec3> {
        let Line { dir, normal, reach } = line;
        let step = (y - x).norm();
        let within = |p: Vec3| ((p - self.start).norm() <= *reach).then_some(p);
        match self.freedom {
            Freedom::Free => Some(y),
            Freedom::Cut { reach } => ((y - self.start).norm() <= reach).then_some(y),
            Freedom::Released { foot, depth } => ((y - foot).norm() <= depth).then_some(y),
            Freedom::Fixed => None,
            Freedom::Surface { crease_guard } => {
                let q = self.query?;
                let mut hint = hints.surface;
                let (p, n) = q.project(&y, &mut hint);
                // Across a thin wall the other side is near too, facing away.
                let jumped = (p - x).norm() > 2.0 * step || n.dot(normal) < SAME_DIRECTION;
                if jumped || q.crease_distance(&p, &mut hints.crease) < crease_guard {
                    return None;
                }
                hints.surface = hint;
                within(p)
            }
            Freedom::Crease { corner_guard } => {
                let q = self.query?;
                let (p, along) = q.project_to_crease(&y, &mut hints.crease)?;
                let jumped = (p - x).norm() > 2.0 * step;
                // Still the same crease: its direction as the one stepped along.
                let same = along.dot(dir).abs() > SAME_DIRECTION;
                if jumped || !same || q.corner_distance(&p, &mut hints.corner) < corner_guard {
                    return None;
                }
                within(p)
            }
        }
    }

    /// The allowed direction of steepest ascent at `x` of what the step
    /// raises, the soft minimum of the scaled Jacobians around (the worst
    /// hex) or their sum (the mean), with the surface normal there (zero
    /// off the surface): from the exact gradients of
    /// [`scaled_jacobian_gradient`].
    fn direction(&self, x: &Vec3, hints: &mut Hints) -> Option<(Vec3, Vec3)> {
        let measured: Vec<(f64, Vec3)> = (self.around.iter().zip(&self.away))
            .map(|(&(h, k), &away)| scaled_jacobian_gradient(&corners(self.hex, h, k, x), k, away))
            .collect();
        let g: Vec3 = match self.objective {
            Objective::Mean(_) => measured.iter().map(|(_, g)| g).sum(),
            Objective::WorstHex => {
                // d soft_min / d s_h = e^(-k (s_h - m)) / sum e^(-k (s - m)).
                let m = measured
                    .iter()
                    .map(|(s, _)| *s)
                    .fold(f64::INFINITY, f64::min);
                let weights: Vec<f64> = (measured.iter())
                    .map(|(s, _)| (-SHARPNESS * (s - m)).exp())
                    .collect();
                let total: f64 = weights.iter().sum();
                (measured.iter().zip(&weights))
                    .map(|((_, g), w)| g * (w / total))
                    .sum()
            }
        };
        let mut normal = Vec3::zeros();
        let g = match self.freedom {
            Freedom::Free | Freedom::Cut { .. } | Freedom::Released { .. } => g,
            Freedom::Fixed => return None,
            Freedom::Surface { .. } => {
                normal = self.query?.project(x, &mut hints.surface).1;
                g - normal * normal.dot(&g)
            }
            Freedom::Crease { .. } => {
                let (_, t) = self.query?.project_to_crease(x, &mut hints.crease)?;
                t * t.dot(&g)
            }
        };
        let len = g.norm();
        (len.is_finite() && len > 0.0).then(|| (g / len, normal))
    }

    /// The first position along the ascent direction, halving from 0.3
    /// local edge lengths, that keeps every hex above the threshold there
    /// and, for the worst hex, keeps the minimum around `v` and raises the
    /// soft minimum; for the mean, leaves no hex below the threshold worse,
    /// raises the sum and keeps the volume within the guard. With the new
    /// scaled Jacobians of the hexes around, the volume change and the
    /// halvings of the step. The search starts [`STEP_GROWTH`] halvings
    /// before the vertex's last kept step, and where that first step is
    /// kept, doubles it while the longer step is kept too.
    pub(crate) fn best_move(
        &self,
        v: usize,
        sj: &[f64],
        hints: &mut Hints,
    ) -> Option<(Vec3, Vec<f64>, f64, usize)> {
        let x = self.hex.positions[v];
        let h = local_length(self.hex, self.around, v);
        if h.is_nan() || h <= 0.0 {
            return None;
        }
        let values: Vec<f64> = self.around.iter().map(|&(hh, _)| sj[hh]).collect();
        let old = Around {
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            soft: soft_min(&values),
            sum: values.iter().sum(),
            values,
        };
        let (dir, normal) = self.direction(&x, hints)?;
        let line = Line {
            dir,
            normal,
            reach: BOUNDARY_REACH * h,
        };
        let step = |halvings: usize, hints: &mut Hints| {
            let t = 0.3 * h * 0.5f64.powi(halvings as i32);
            self.kept_at(&x, x + dir * t, &line, &old, hints)
        };
        let first = self
            .last_halvings
            .map_or(0, |k| k.saturating_sub(STEP_GROWTH));
        for halvings in first..HALVINGS {
            let Some(kept) = step(halvings, hints) else {
                continue;
            };
            let mut best = (kept, halvings);
            if halvings == first {
                for longer in (0..first).rev() {
                    match step(longer, hints) {
                        Some(kept) => best = (kept, longer),
                        None => break,
                    }
                }
            }
            let ((y, new, dv), halvings) = best;
            return Some((y, new, dv, halvings));
        }
        None
    }

    /// Whether the vertex at `x`, stepped to `y` and admitted there, keeps
    /// every rule of [`Mover::best_move`]: then its position, the new scaled
    /// Jacobians of the hexes around (`old` before) and the volume change.
    fn kept_at(
        &self,
        x: &Vec3,
        y: Vec3,
        line: &Line,
        old: &Around,
        hints: &mut Hints,
    ) -> Option<(Vec3, Vec<f64>, f64)> {
        let y = self.admit(x, y, line, hints)?;
        let new = self.jacobians(&y);
        let kept = new
            .iter()
            .zip(&old.values)
            .all(|(n, o)| *o < self.below || *n >= self.below);
        // A hex the vertex cannot change (its worst frame away from the
        // vertex) keeps its value only to rounding.
        let rises = match self.objective {
            Objective::WorstHex => {
                let new_min = new.iter().copied().fold(f64::INFINITY, f64::min);
                new_min >= (old.min - ROUNDING).max(self.floor) && soft_min(&new) > old.soft
            }
            Objective::Mean(_) => {
                let poor_held = new
                    .iter()
                    .zip(&old.values)
                    .all(|(n, o)| *o >= self.below || *n >= (o - ROUNDING).max(self.floor));
                poor_held && new.iter().sum::<f64>() > old.sum
            }
        };
        if !(kept && rises && self.edges_kept(x, &y)) {
            return None;
        }
        let dv = self.volume.map_or(0.0, |_| self.volume_change(x, &y));
        let within = self
            .volume
            .is_none_or(|(now, input, allowed)| (now + dv - input).abs() <= allowed);
        within.then_some((y, new, dv))
    }
}

/// The scaled Jacobians of the hexes around a vertex before its move, with
/// what the line search compares each trial with.
struct Around {
    values: Vec<f64>,
    min: f64,
    soft: f64,
    sum: f64,
}

/// The line search of one vertex: its unit direction, the surface normal
/// where it starts (zero off the surface), and how far from where the
/// ascent found it the vertex may end.
struct Line {
    dir: Vec3,
    normal: Vec3,
    reach: f64,
}

/// Cosine (of the default feature angle, 35 degrees) above which two
/// directions count as the same: a projected crease segment as the crease
/// stepped along, and two surface normals as one sheet (a vertex at least
/// [`CREASE_GAP`] from any crease sees no sharper turn within one step;
/// across a thin wall the normal faces the other way).
const SAME_DIRECTION: f64 = 0.819;

/// A smooth lower bound of the minimum: min - ln(sum exp(-k (s - min))) / k.
fn soft_min(values: &[f64]) -> f64 {
    let m = values.iter().copied().fold(f64::INFINITY, f64::min);
    if !m.is_finite() {
        return m;
    }
    let sum: f64 = values.iter().map(|s| (-SHARPNESS * (s - m)).exp()).sum();
    m - sum.ln() / SHARPNESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_soft_minimum_is_below_the_minimum_and_close_to_it() {
        let s = [0.3, 0.9, 0.95];
        let m = soft_min(&s);
        assert!(m <= 0.3 && m > 0.3 - 1e-6, "{m}");
        // Two equal worst values: ln 2 / 30 below.
        let m = soft_min(&[0.3, 0.3]);
        assert!((m - (0.3 - 2f64.ln() / SHARPNESS)).abs() < 1e-15);
    }
}
