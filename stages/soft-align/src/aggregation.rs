//! Graph algorithms of the quaternion field multigrid ([`crate::multigrid`]):
//! aggregates of nodes and the two-step graph they are taken on at the
//! finest level. Index order only, so the result does not depend on the
//! input's orientation.

use crate::block_sparse::BlockMatrix;

/// Aggregates of the nodes of a level, by the standard three passes
/// (a node with all neighbours free seeds an aggregate of itself and its
/// neighbours; leftovers join a neighbouring aggregate; the rest group
/// with their free neighbours), in index order.
pub fn aggregate(a: &BlockMatrix) -> (Vec<usize>, usize) {
    let n = a.rows();
    let free = usize::MAX;
    let mut of = vec![free; n];
    let neighbors = |i: usize| {
        a.indices[a.offsets[i]..a.offsets[i + 1]]
            .iter()
            .copied()
            .filter(move |&j| j != i)
    };
    let mut count = 0;
    for i in 0..n {
        if of[i] == free && neighbors(i).all(|j| of[j] == free) {
            of[i] = count;
            for j in neighbors(i) {
                of[j] = count;
            }
            count += 1;
        }
    }
    let first = of.clone();
    for i in 0..n {
        if of[i] == free {
            if let Some(j) = neighbors(i).find(|&j| first[j] != free) {
                of[i] = first[j];
            }
        }
    }
    for i in 0..n {
        if of[i] == free {
            of[i] = count;
            for j in neighbors(i) {
                if of[j] == free {
                    of[j] = count;
                }
            }
            count += 1;
        }
    }
    (of, count)
}

/// The graph of nodes within two steps of each other (without the diagonal).
pub fn squared(g: &BlockMatrix) -> BlockMatrix {
    let mut offsets = vec![0];
    let mut indices = Vec::new();
    let mut mark = vec![usize::MAX; g.rows()];
    for i in 0..g.rows() {
        let start = indices.len();
        mark[i] = i;
        for k in g.offsets[i]..g.offsets[i + 1] {
            let j = g.indices[k];
            for &m in std::iter::once(&j).chain(&g.indices[g.offsets[j]..g.offsets[j + 1]]) {
                if mark[m] != i {
                    mark[m] = i;
                    indices.push(m);
                }
            }
        }
        indices[start..].sort_unstable();
        offsets.push(indices.len());
    }
    BlockMatrix {
        cols: g.rows(),
        offsets,
        indices,
        blocks: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path graph of `n` nodes.
    fn path(n: usize) -> BlockMatrix {
        let rows = (0..n)
            .map(|i| {
                let mut r = Vec::new();
                if i > 0 {
                    r.push(i - 1);
                }
                r.push(i);
                if i + 1 < n {
                    r.push(i + 1);
                }
                r
            })
            .collect::<Vec<_>>();
        let mut offsets = vec![0];
        let mut indices = Vec::new();
        for r in rows {
            indices.extend(r);
            offsets.push(indices.len());
        }
        BlockMatrix {
            cols: n,
            offsets,
            indices,
            blocks: Vec::new(),
        }
    }

    #[test]
    fn aggregates_cover_every_node_with_connected_groups() {
        let g = path(10);
        let (of, count) = aggregate(&g);
        assert_eq!(of, vec![0, 0, 1, 1, 1, 2, 2, 2, 3, 3]);
        assert_eq!(count, 4);
        let (of2, count2) = aggregate(&squared(&g));
        assert_eq!(count2, 2);
        assert!(of2.iter().all(|&a| a < count2));
        // Two steps on a path: node 4 reaches 2, 3, 5 and 6.
        let sq = squared(&g);
        assert_eq!(&sq.indices[sq.offsets[4]..sq.offsets[5]], &[2, 3, 5, 6]);
    }
}
