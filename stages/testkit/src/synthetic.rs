//! Synthetic maps for tests and benchmarks, so extraction can be exercised
//! without the stages before it: a map given as a function of position, and
//! the unrolling of a periodic solid (a torus cut open by Sec. 7.1's cut).

use std::collections::VecDeque;

use polycube_mesh::{NONE, TetMesh, Vec3};
use polycube_pipeline::{CubeRotation, Cut, Transition};

/// f = `f(position)` at every chart vertex: a map without transitions.
pub fn map_of_positions(mesh: &TetMesh, cut: &Cut, f: impl Fn(&Vec3) -> Vec3) -> Vec<Vec3> {
    cut.chart
        .vertex_origin
        .iter()
        .map(|&v| f(&mesh.positions()[v]))
        .collect()
}

fn apply(t: &Transition, x: &Vec3) -> Vec3 {
    t.rotation.matrix() * x + t.translation
}

/// The k-th power of `g` (negative k: of its inverse).
pub fn power(g: &Transition, k: i32) -> Transition {
    let step = if k >= 0 {
        *g
    } else {
        let r = g.rotation.inverse();
        Transition {
            rotation: r,
            translation: -(r.matrix() * g.translation),
        }
    };
    let mut out = Transition {
        rotation: CubeRotation::IDENTITY,
        translation: Vec3::zeros(),
    };
    for _ in 0..k.unsigned_abs() {
        out = Transition {
            rotation: step.rotation.compose(out.rotation),
            translation: apply(&step, &out.translation),
        };
    }
    out
}

/// Unrolls a solid whose map is known up to a deck transformation: `base`
/// gives f at every mesh vertex up to powers of `deck` (f(v) and
/// deck^k(f(v)) name the same place), as for the angle around a torus's axis.
///
/// Lifts are propagated through the facets that are not cut, each new chart
/// vertex taking the power of `deck` (|k| <= 3) nearest its tet's lifted
/// corners, so the cut-open chart gets a continuous map; each cut patch's
/// transition is the power relating its two sides, which must be the same
/// over the patch. Returns the map per chart vertex and one transition per
/// patch, or what went wrong.
pub fn unrolled_map(
    mesh: &TetMesh,
    cut: &Cut,
    base: &[Vec3],
    deck: &Transition,
) -> Result<(Vec<Vec3>, Vec<Transition>), String> {
    let conn = mesh.conn();
    let tets = mesh.tets();
    let chart = &cut.chart;
    let powers: Vec<(i32, Transition)> = (-3..=3).map(|k| (k, power(deck, k))).collect();
    let nearest = |b: &Vec3, to: &Vec3| {
        powers
            .iter()
            .map(|(_, g)| apply(g, b))
            .min_by(|p, q| (p - to).norm().total_cmp(&(q - to).norm()))
            .unwrap_or(*b)
    };
    let is_cut = {
        let mut marks = vec![false; conn.facets.len()];
        for &f in &cut.cut_facets {
            marks[f] = true;
        }
        marks
    };
    let mut lift: Vec<Option<Vec3>> = vec![None; chart.vertex_count()];
    let mut visited = vec![false; tets.len()];
    let mut queue = VecDeque::new();
    for start in 0..tets.len() {
        if visited[start] {
            continue;
        }
        visited[start] = true;
        queue.push_back(start);
        let anchor = base[tets[start][0]];
        for k in 0..4 {
            let cv = chart.tet_vertices[start][k];
            if lift[cv].is_none() {
                lift[cv] = Some(nearest(&base[tets[start][k]], &anchor));
            }
        }
        while let Some(t) = queue.pop_front() {
            for k in 0..4 {
                let (n, f) = (conn.tet_neighbors[t][k], conn.tet_facets[t][k]);
                if n == NONE || is_cut[f] || visited[n] {
                    continue;
                }
                visited[n] = true;
                let known: Vec<Vec3> = chart.tet_vertices[n]
                    .iter()
                    .filter_map(|&cv| lift[cv])
                    .collect();
                let centre = known.iter().sum::<Vec3>() / known.len().max(1) as f64;
                for l in 0..4 {
                    let cv = chart.tet_vertices[n][l];
                    if lift[cv].is_none() {
                        lift[cv] = Some(nearest(&base[tets[n][l]], &centre));
                    }
                }
                queue.push_back(n);
            }
        }
    }
    let map: Vec<Vec3> = lift
        .into_iter()
        .map(|l| l.unwrap_or_else(Vec3::zeros))
        .collect();

    let mut patch_power: Vec<Option<i32>> = vec![None; cut.patch_count];
    for (i, &f) in cut.cut_facets.iter().enumerate() {
        let [from, to] = cut.sides[i];
        let scale = 1.0 + map.iter().map(|p| p.amax()).fold(0.0, f64::max);
        let mut found = None;
        'powers: for (k, g) in &powers {
            for &v in &conn.facets[f] {
                let a = chart.try_corner(tets, from, v).map(|c| map[c]);
                let b = chart.try_corner(tets, to, v).map(|c| map[c]);
                match (a, b) {
                    (Some(a), Some(b)) if (apply(g, &a) - b).norm() <= 1e-9 * scale => {}
                    _ => continue 'powers,
                }
            }
            found = Some(*k);
            break;
        }
        let k = found.ok_or_else(|| {
            format!("cut facet {f}: no power of the deck transformation relates its sides")
        })?;
        let p = cut.patch_of[i];
        match patch_power[p] {
            None => patch_power[p] = Some(k),
            Some(q) if q == k => {}
            Some(q) => {
                return Err(format!(
                    "cut patch {p}: facets disagree on the transition (powers {q} and {k})"
                ));
            }
        }
    }
    let transitions = patch_power
        .into_iter()
        .map(|k| power(deck, k.unwrap_or(0)))
        .collect();
    Ok((map, transitions))
}

/// For a solid of revolution about the z axis with a rectangular section
/// (the square torus): f per mesh vertex up to the deck transformation, as
/// (angle, height, radius) scaled to `counts` hexes per full turn, over the
/// height range and over the radial range. (Angle, height, radius) is
/// right-handed like (x, y, z), so the map keeps orientation. Returns the
/// base map and the deck transformation (a shift by `counts[0]` in x).
pub fn axial_unrolling(mesh: &TetMesh, counts: [f64; 3]) -> (Vec<Vec3>, Transition) {
    let radius = |p: &Vec3| p.x.hypot(p.y);
    let p = mesh.positions();
    let (r_lo, r_hi) = p.iter().fold((f64::INFINITY, 0.0f64), |(a, b), q| {
        (a.min(radius(q)), b.max(radius(q)))
    });
    let (z_lo, z_hi) = p
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q.z), b.max(q.z))
        });
    let turn = 2.0 * std::f64::consts::PI;
    let base = p
        .iter()
        .map(|q| {
            Vec3::new(
                counts[0] * q.y.atan2(q.x).rem_euclid(turn) / turn,
                counts[1] * (q.z - z_lo) / (z_hi - z_lo),
                counts[2] * (radius(q) - r_lo) / (r_hi - r_lo),
            )
        })
        .collect();
    (
        base,
        Transition {
            rotation: CubeRotation::IDENTITY,
            translation: Vec3::new(counts[0], 0.0, 0.0),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn powers_compose_and_invert() {
        let rotation = CubeRotation::all()
            .find(|r| r.matrix()[(1, 2)] == -1.0 && r.matrix()[(0, 0)] == 1.0)
            .unwrap();
        let g = Transition {
            rotation,
            translation: Vec3::new(5.0, 2.0, 0.0),
        };
        let x = Vec3::new(0.5, 1.0, 1.5);
        let twice = apply(&power(&g, 2), &x);
        assert!((twice - apply(&g, &apply(&g, &x))).norm() < 1e-12);
        assert!((apply(&power(&g, -1), &apply(&g, &x)) - x).norm() < 1e-12);
        assert!((apply(&power(&g, 4), &x) - (x + Vec3::new(20.0, 0.0, 0.0))).norm() < 1e-12);
    }
}
