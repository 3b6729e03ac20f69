//! Sec. 7.3: rounding the rotation of each cut patch's transition to one of
//! the 24 chiral cube rotations, so that transitions compose to the identity
//! around every cut edge (eq. 10).
//!
//! The map's Jacobian follows the field (grad f ~ R), and across a cut facet
//! f_to = phi f_from, so the transition's rotation is best fitted by
//! R_to R_from^T, summed (area-weighted) over the patch's cut facets. Around a
//! cut edge with two cut facets both belong to one patch and are crossed in
//! opposite directions, so eq. 10 holds for any rotation. At a complex cut
//! edge the patches met form a word that must compose to the identity: the
//! greedy of the paper fixes every undetermined patch there but one to its
//! best fit and gives the last the rotation the word implies, then moves on
//! to complex edges touching a patch just determined.

use std::collections::VecDeque;

use nalgebra::Matrix3;

use polycube_mesh::TetMesh;
use polycube_pipeline::{CubeRotation, Cut, StageError};

use crate::seams::{Crossing, compose_crossings, quaternion_matrix, walk_around_edge};

/// The rounded rotations, one per cut patch, and how they were chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct RoundedTransitions {
    /// One rotation per cut patch.
    pub rotations: Vec<CubeRotation>,
    /// Patches whose rotation was implied by eq. 10 at a complex edge rather
    /// than fitted (at most one per complex edge chain).
    pub implied: Vec<usize>,
    /// Per patch, trace(R^T M) / (3 sum of weights): 1 when the field on both
    /// sides differs by exactly the chosen rotation, lower when it disagrees.
    pub fit: Vec<f64>,
}

/// The cut-facet crossings around interior edge `e`, as a closed loop.
pub fn edge_word(
    mesh: &TetMesh,
    cut: &Cut,
    cut_index: &[Option<usize>],
    e: usize,
) -> Vec<Crossing> {
    let conn = mesh.conn();
    let f = conn.edge_facets.row(e)[0];
    let start = conn.facet_tets[f][0];
    let (crossings, _) = walk_around_edge(mesh, cut_index, Some(cut), e, start, f);
    crossings.into_iter().filter(|c| c.cut.is_some()).collect()
}

/// Per cut patch, the sum over its cut facets of area * R_to R_from^T, and
/// the summed area.
fn fit_matrices(
    mesh: &TetMesh,
    cut: &Cut,
    quaternions: &[[f64; 4]],
) -> (Vec<Matrix3<f64>>, Vec<f64>) {
    let conn = mesh.conn();
    let p = mesh.positions();
    let mut m = vec![Matrix3::zeros(); cut.patch_count];
    let mut w = vec![0.0; cut.patch_count];
    for (i, &f) in cut.cut_facets.iter().enumerate() {
        let [a, b, c] = conn.facets[f].map(|v| p[v]);
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        let [from, to] = cut.sides[i];
        let r =
            quaternion_matrix(&quaternions[to]) * quaternion_matrix(&quaternions[from]).transpose();
        m[cut.patch_of[i]] += area * r;
        w[cut.patch_of[i]] += area;
    }
    (m, w)
}

fn score(r: CubeRotation, m: &Matrix3<f64>) -> f64 {
    r.matrix().component_mul(m).sum()
}

/// Rounds the transition rotations of every cut patch from the field
/// (`quaternions`, one per tet). Fails when a complex edge whose patches were
/// all fixed through other edges does not compose to the identity, or when
/// no rotation of its last patch can make it do so.
pub fn round_transitions(
    mesh: &TetMesh,
    cut: &Cut,
    quaternions: &[[f64; 4]],
) -> Result<RoundedTransitions, StageError> {
    if quaternions.len() != mesh.tet_count() {
        return Err(StageError::precondition(format!(
            "the rotation field has {} quaternions for {} tets",
            quaternions.len(),
            mesh.tet_count()
        )));
    }
    let conn = mesh.conn();
    let (m, w) = fit_matrices(mesh, cut, quaternions);
    let best: Vec<CubeRotation> = m.iter().map(CubeRotation::nearest).collect();
    let cut_index = cut.cut_index_of_facets(conn.facets.len());
    let words: Vec<Vec<Crossing>> = cut
        .complex_edges
        .iter()
        .map(|&e| edge_word(mesh, cut, &cut_index, e))
        .collect();
    let mut edges_of_patch = vec![Vec::new(); cut.patch_count];
    for (k, word) in words.iter().enumerate() {
        for c in word {
            let p = c.cut.expect("word holds cut crossings").0;
            if edges_of_patch[p].last() != Some(&k) {
                edges_of_patch[p].push(k);
            }
        }
    }

    let mut rotation: Vec<Option<CubeRotation>> = vec![None; cut.patch_count];
    let mut implied = Vec::new();
    let mut done = vec![false; words.len()];
    for seed in 0..words.len() {
        if done[seed] {
            continue;
        }
        let mut queue = VecDeque::from([seed]);
        while let Some(k) = queue.pop_front() {
            if done[k] {
                continue;
            }
            done[k] = true;
            let mut open: Vec<usize> = Vec::new();
            for c in &words[k] {
                let p = c.cut.expect("cut crossing").0;
                if rotation[p].is_none() && !open.contains(&p) {
                    open.push(p);
                }
            }
            // The patch with the least evidence (area) takes the implied rotation.
            open.sort_by(|&a, &b| w[b].total_cmp(&w[a]).then(a.cmp(&b)));
            if let Some((&last, fitted)) = open.split_last() {
                for &p in fitted {
                    rotation[p] = Some(best[p]);
                }
                let fixed: Vec<CubeRotation> = rotation
                    .iter()
                    .map(|r| r.unwrap_or(CubeRotation::IDENTITY))
                    .collect();
                let mut choice: Option<(f64, CubeRotation)> = None;
                for r in CubeRotation::all() {
                    let mut trial = fixed.clone();
                    trial[last] = r;
                    if compose_crossings(&words[k], &trial) == CubeRotation::IDENTITY {
                        let s = score(r, &m[last]);
                        if choice.is_none_or(|(best_s, _)| s > best_s) {
                            choice = Some((s, r));
                        }
                    }
                }
                let Some((_, r)) = choice else {
                    return Err(StageError::Failed(format!(
                        "no cube rotation of cut patch {last} makes the transitions compose to the identity around complex cut edge {}",
                        cut.complex_edges[k]
                    )));
                };
                rotation[last] = Some(r);
                if r != best[last] {
                    implied.push(last);
                }
                for &p in &open {
                    queue.extend(edges_of_patch[p].iter().copied().filter(|&j| !done[j]));
                }
            }
        }
    }
    let rotations: Vec<CubeRotation> = rotation
        .iter()
        .enumerate()
        .map(|(p, r)| r.unwrap_or(best[p]))
        .collect();
    for (k, word) in words.iter().enumerate() {
        if compose_crossings(word, &rotations) != CubeRotation::IDENTITY {
            return Err(StageError::Failed(format!(
                "the transitions fixed through other complex cut edges do not compose to the identity around complex cut edge {}",
                cut.complex_edges[k]
            )));
        }
    }
    let fit = (0..cut.patch_count)
        .map(|p| {
            if w[p] > 0.0 {
                score(rotations[p], &m[p]) / (3.0 * w[p])
            } else {
                1.0
            }
        })
        .collect();
    implied.sort_unstable();
    Ok(RoundedTransitions {
        rotations,
        implied,
        fit,
    })
}

/// The composition of the transitions around every cut edge, in the order of
/// `cut.cut_edges`: all must be the identity for interior regularity (eq. 10).
pub fn cut_edge_compositions(
    mesh: &TetMesh,
    cut: &Cut,
    rotations: &[CubeRotation],
) -> Vec<CubeRotation> {
    let cut_index = cut.cut_index_of_facets(mesh.conn().facets.len());
    cut.cut_edges
        .iter()
        .map(|&e| compose_crossings(&edge_word(mesh, cut, &cut_index, e), rotations))
        .collect()
}
