//! Sec. 6.1 with Sec. 7.2: the Poisson energy (eq. 5)
//! sum_t vol_t ||grad f - R_t||^2 over the cut-open mesh, subject to every
//! boundary facet lying in a plane normal to its axis (eq. 7), edges between
//! same-axis patches being axis-aligned (eq. 8) and f_to = R f_from + T across
//! cut facets (eq. 9), solved exactly.
//!
//! Why elimination rather than a KKT system: every constraint equates two
//! coordinates up to sign and a translation, so they are eliminated exactly
//! (see [`crate::elimination`]): each coordinate of each chart vertex becomes
//! either a free coordinate, a plane coordinate shared by a whole patch, or
//! one of those rotated and translated across a seam. What is left is a
//! smaller symmetric positive definite system (the saddle-point KKT matrix
//! would be indefinite, about twice the size, and need an LDL^T with pivoting)
//! whose unknowns are exactly the quantities quantization (Sec. 8) rounds:
//! one plane variable per patch (or per group of patches the constraints force
//! coplanar) and three translation components per cut patch, minus those
//! fixed by cycles of constraints. The translation null space (f and T move
//! together) is removed by pinning one free vertex at its stage I position.
//!
//! [`AlignmentSystem`] factors the matrix once. Fixing reduced variables (the
//! greedy rounding of Sec. 8) is then a bordered solve: with X = K^-1 E for
//! the fixed set, y = y* + X lambda where (E^T X) lambda = v - E^T y*, one
//! back-substitution per newly fixed variable and a small dense solve.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector, Matrix3};

use polycube_mesh::{TetMesh, Vec3};
use polycube_pipeline::{Axis, CubeRotation, Cut, StageError};

use crate::elimination::{AffineUnionFind, Lin, Reduction, reduce};
use crate::seams::{BoundaryGraph, quaternion_matrix};
use crate::sparse_solve::{Factor, sum_repeated};

/// What a reduced (global) variable stands for.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableKind {
    /// The plane coordinate of the listed patches, along `dimension` in the
    /// chart frame of the first patch's first facet.
    Plane {
        /// Patches in this plane.
        patches: Vec<usize>,
        /// The coordinate, 0..3.
        dimension: usize,
    },
    /// The common coordinate of a polycube edge between two patches of the
    /// same axis (eq. 8).
    EdgeLine {
        /// The coordinate, 0..3.
        dimension: usize,
    },
    /// Component `component` of the translation of cut patch `cut_patch`.
    Translation {
        /// The cut patch.
        cut_patch: usize,
        /// 0, 1 or 2.
        component: usize,
    },
    /// A coordinate that a cycle of constraints ties to the translations.
    Derived,
}

/// One reduced variable of the system.
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedVariable {
    /// What it is.
    pub kind: VariableKind,
}

/// An eq. 8 constraint: chart vertices `a` and `b` share coordinate `dimension`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EdgeConstraint {
    /// Chart vertex.
    pub a: usize,
    /// Chart vertex.
    pub b: usize,
    /// The coordinate they share.
    pub dimension: usize,
}

/// The values of every reduced unknown: free coordinates first, then the
/// reduced variables in [`AlignmentSystem::variables`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignmentSolution {
    /// The unknowns.
    pub values: Vec<f64>,
}

/// The constrained Poisson problem of stage II, eliminated and factored.
#[derive(Debug)]
pub struct AlignmentSystem {
    chart_vertices: usize,
    locals: usize,
    variables: Vec<ReducedVariable>,
    row_start: Vec<usize>,
    row_entries: Vec<(usize, f64)>,
    row_constant: Vec<f64>,
    translation_rows: Vec<Vec<(usize, f64)>>,
    patch_planes: Vec<Vec<(usize, f64)>>,
    edge_constraints: Vec<EdgeConstraint>,
    factor: Factor,
    rhs: Vec<f64>,
    unconstrained: Vec<f64>,
    columns: HashMap<usize, Vec<f64>>,
}

/// The inputs of stage II, all in chart frames.
#[derive(Debug, Clone, Copy)]
pub struct AlignmentInput<'a> {
    /// The mesh.
    pub mesh: &'a TetMesh,
    /// The cut and its chart.
    pub cut: &'a Cut,
    /// One label per boundary facet.
    pub labels: &'a [Axis],
    /// Patch of each boundary facet (any labelling of connected same-label regions).
    pub patch_of: &'a [usize],
    /// Number of patches.
    pub patch_count: usize,
    /// One rotation per cut patch.
    pub rotations: &'a [CubeRotation],
    /// The field, one quaternion per tet.
    pub quaternions: &'a [[f64; 4]],
    /// The stage I map, one position per chart vertex (chooses eq. 8 axes and the pin).
    pub map: &'a [Vec3],
    /// The boundary graph for `rotations`.
    pub graph: &'a BoundaryGraph,
}

/// What the coordinates of one union-find class (named by its root slot) are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Unconstrained: a free coordinate of the Poisson solve (or a pin).
    Free,
    /// A plane (eq. 7) or polycube edge line (eq. 8) holds a member: a
    /// reduced variable quantization rounds.
    Constrained,
    /// Unconstrained, but a cycle of cut constraints ties its value to the
    /// translations.
    Derived,
}

/// Pivot priorities of [`reduce`] (lowest eliminated first): derived
/// coordinates go first, then translations, so planes and edge lines stay
/// the reduced variables wherever the constraints allow.
const PIVOT_DERIVED: u8 = 0;
const PIVOT_TRANSLATION: u8 = 1;
const PIVOT_PLANE_OR_EDGE: u8 = 2;

/// The slot of coordinate `k` of chart vertex `c`.
fn slot(c: usize, k: usize) -> usize {
    3 * c + k
}

/// The constraints of eq. 7-9 as relations between coordinate slots.
struct Relations {
    uf: AffineUnionFind,
    /// Slots a plane or an edge line holds.
    constrained: Vec<bool>,
    edge_constraints: Vec<EdgeConstraint>,
}

/// The classes of [`Relations`]: each slot's root, sign and offset, and what
/// each root is.
struct Classes {
    /// Per slot: `(root, sign, offset)` with slot = sign root + offset.
    found: Vec<(usize, f64, Lin)>,
    /// Cycle residuals `(root, coefficient, translations)`, each `= 0`.
    residuals: Vec<(usize, f64, Lin)>,
    /// Per root slot (meaningless elsewhere).
    role: Vec<Role>,
    /// Roots of the plane slot of some boundary facet.
    is_plane_slot: Vec<bool>,
    /// Per root that is not free: its index among the global unknowns.
    g0_of_root: Vec<usize>,
    /// The roots that are not free, in slot order.
    g0_roots: Vec<usize>,
}

/// The expansion of every slot in the solve's unknowns (free coordinates,
/// then reduced variables): `row_entries[row_start[s]..row_start[s + 1]]`
/// plus `row_constant[s]`.
struct SlotRows {
    locals: usize,
    row_start: Vec<usize>,
    row_entries: Vec<(usize, f64)>,
    row_constant: Vec<f64>,
}

fn check_input(input: &AlignmentInput) -> Result<(), StageError> {
    let AlignmentInput {
        mesh,
        cut,
        labels,
        rotations,
        quaternions,
        map,
        ..
    } = *input;
    let conn = mesh.conn();
    let nc = cut.chart.vertex_count();
    if map.len() != nc
        || labels.len() != conn.boundary.len()
        || quaternions.len() != mesh.tet_count()
    {
        return Err(StageError::precondition(format!(
            "stage II needs a map per chart vertex ({} for {nc}), a label per boundary facet ({} for {}) and a quaternion per tet ({} for {})",
            map.len(),
            labels.len(),
            conn.boundary.len(),
            quaternions.len(),
            mesh.tet_count()
        )));
    }
    if rotations.len() != cut.patch_count {
        return Err(StageError::precondition(format!(
            "{} transitions for {} cut patches",
            rotations.len(),
            cut.patch_count
        )));
    }
    Ok(())
}

/// Relates the slots the constraints tie: across each cut facet f_to = R
/// f_from + T (eq. 9), the three corners of each boundary facet in its
/// plane (eq. 7), the two ends of each edge between patches of opposite
/// labels along one coordinate (eq. 8).
fn eliminate(input: &AlignmentInput) -> Relations {
    let nc = input.cut.chart.vertex_count();
    let mut relations = Relations {
        uf: AffineUnionFind::new(3 * nc),
        constrained: vec![false; 3 * nc],
        edge_constraints: Vec::new(),
    };
    glue_cut(input, &mut relations.uf);
    relate_planes(input, &mut relations);
    relate_edges(input, &mut relations);
    relations
}

/// Eq. 9: each coordinate on the `to` side of a cut facet is the rotated
/// coordinate on the `from` side plus its patch's translation.
fn glue_cut(input: &AlignmentInput, uf: &mut AffineUnionFind) {
    let AlignmentInput {
        mesh,
        cut,
        rotations,
        ..
    } = *input;
    let conn = mesh.conn();
    let chart = &cut.chart;
    for (i, &f) in cut.cut_facets.iter().enumerate() {
        let [a, b] = cut.sides[i];
        let p = cut.patch_of[i];
        for v in conn.facets[f] {
            let ca = chart.corner(mesh.tets(), a, v);
            let cb = chart.corner(mesh.tets(), b, v);
            for k in 0..3 {
                let image = rotations[p].apply(Axis::along(k, true));
                let d = image.dimension();
                uf.relate(
                    slot(cb, d),
                    slot(ca, k),
                    image.sign(),
                    &vec![(3 * p + d, 1.0)],
                );
            }
        }
    }
}

/// Eq. 7: the corners of a boundary facet share the coordinate of its label.
fn relate_planes(input: &AlignmentInput, relations: &mut Relations) {
    let AlignmentInput {
        mesh, cut, labels, ..
    } = *input;
    for (b, facet) in mesh.conn().boundary.iter().enumerate() {
        let d = labels[b].dimension();
        let c = facet
            .vertices
            .map(|v| cut.chart.corner(mesh.tets(), facet.tet, v));
        for &ci in &c[1..] {
            relations
                .uf
                .relate(slot(ci, d), slot(c[0], d), 1.0, &Vec::new());
        }
        for ci in c {
            relations.constrained[slot(ci, d)] = true;
        }
    }
}

/// Eq. 8: an edge between two patches of opposite labels keeps the
/// coordinate (other than the label's) along which the stage I map moves
/// least.
fn relate_edges(input: &AlignmentInput, relations: &mut Relations) {
    let AlignmentInput {
        mesh,
        cut,
        labels,
        map,
        graph,
        ..
    } = *input;
    let conn = mesh.conn();
    for (b, facet) in conn.boundary.iter().enumerate() {
        for n in &graph.neighbors[b] {
            if b < n.facet && n.rotation.apply(labels[b]) == labels[n.facet].opposite() {
                let [u, v] = conn.edges[n.edge];
                let (cu, cv) = (
                    cut.chart.corner(mesh.tets(), facet.tet, u),
                    cut.chart.corner(mesh.tets(), facet.tet, v),
                );
                let dir = map[cu] - map[cv];
                let e = labels[b].dimension();
                let j = (0..3)
                    .filter(|&j| j != e)
                    .min_by(|&x, &y| dir[x].abs().total_cmp(&dir[y].abs()))
                    .unwrap_or(0);
                relations
                    .uf
                    .relate(slot(cu, j), slot(cv, j), 1.0, &Vec::new());
                relations.constrained[slot(cu, j)] = true;
                relations.constrained[slot(cv, j)] = true;
                relations.edge_constraints.push(EdgeConstraint {
                    a: cu,
                    b: cv,
                    dimension: j,
                });
            }
        }
    }
}

/// The classes of `relations`: a root is constrained when any member is,
/// derived when a cycle ties its value to the translations, else free.
fn classify(input: &AlignmentInput, relations: &mut Relations) -> Classes {
    let AlignmentInput {
        mesh, cut, labels, ..
    } = *input;
    let n = 3 * cut.chart.vertex_count();
    let found: Vec<(usize, f64, Lin)> = (0..n).map(|s| relations.uf.find(s)).collect();
    let residuals = relations.uf.residuals();
    let mut role = vec![Role::Free; n];
    let mut is_plane_slot = vec![false; n];
    for (b, facet) in mesh.conn().boundary.iter().enumerate() {
        let corner = cut.chart.corner(mesh.tets(), facet.tet, facet.vertices[0]);
        is_plane_slot[found[slot(corner, labels[b].dimension())].0] = true;
    }
    for s in 0..n {
        if relations.constrained[s] {
            role[found[s].0] = Role::Constrained;
        }
    }
    for (r, c, _) in &residuals {
        if *c != 0.0 && role[*r] == Role::Free {
            role[*r] = Role::Derived;
        }
    }
    let mut g0_of_root = vec![usize::MAX; n];
    let mut g0_roots = Vec::new();
    for r in 0..n {
        if found[r].0 == r && role[r] != Role::Free {
            g0_of_root[r] = g0_roots.len();
            g0_roots.push(r);
        }
    }
    Classes {
        found,
        residuals,
        role,
        is_plane_slot,
        g0_of_root,
        g0_roots,
    }
}

/// Reduces the global unknowns (the roots that are not free, then three
/// translation components per cut patch) by the cycle residuals.
fn reduce_globals(classes: &Classes, cut_patches: usize) -> Reduction {
    let nh = classes.g0_roots.len();
    let n0 = nh + 3 * cut_patches;
    let rows: Vec<Vec<(usize, f64)>> = classes
        .residuals
        .iter()
        .map(|(r, c, l)| {
            let mut row: Vec<(usize, f64)> = l.iter().map(|&(k, v)| (nh + k, v)).collect();
            if *c != 0.0 {
                row.push((classes.g0_of_root[*r], *c));
            }
            row
        })
        .collect();
    let priority: Vec<u8> = (0..n0)
        .map(|i| {
            if i >= nh {
                PIVOT_TRANSLATION
            } else if classes.role[classes.g0_roots[i]] == Role::Derived {
                PIVOT_DERIVED
            } else {
                PIVOT_PLANE_OR_EDGE
            }
        })
        .collect();
    reduce(n0, &rows, &priority)
}

/// What each reduced variable stands for (planes without their patches yet).
fn reduced_variables(classes: &Classes, reduction: &Reduction) -> Vec<ReducedVariable> {
    let nh = classes.g0_roots.len();
    reduction
        .free
        .iter()
        .map(|&i| {
            let kind = if i >= nh {
                VariableKind::Translation {
                    cut_patch: (i - nh) / 3,
                    component: (i - nh) % 3,
                }
            } else if classes.role[classes.g0_roots[i]] == Role::Derived {
                VariableKind::Derived
            } else if classes.is_plane_slot[classes.g0_roots[i]] {
                VariableKind::Plane {
                    patches: Vec::new(),
                    dimension: classes.g0_roots[i] % 3,
                }
            } else {
                VariableKind::EdgeLine {
                    dimension: classes.g0_roots[i] % 3,
                }
            };
            ReducedVariable { kind }
        })
        .collect()
}

/// Each patch's plane coordinate in the reduced variables; a plane that is
/// one variable learns its patches.
fn patch_planes(
    input: &AlignmentInput,
    classes: &Classes,
    reduction: &Reduction,
    variables: &mut [ReducedVariable],
) -> Vec<Vec<(usize, f64)>> {
    let AlignmentInput {
        mesh, cut, labels, ..
    } = *input;
    let nh = classes.g0_roots.len();
    let mut patch_planes = vec![Vec::new(); input.patch_count];
    for (b, facet) in mesh.conn().boundary.iter().enumerate() {
        let p = input.patch_of[b];
        if !patch_planes[p].is_empty() {
            continue;
        }
        let s = slot(
            cut.chart.corner(mesh.tets(), facet.tet, facet.vertices[0]),
            labels[b].dimension(),
        );
        let (r, sign, off) = &classes.found[s];
        let mut expr: Vec<(usize, f64)> = reduction.expression[classes.g0_of_root[*r]]
            .iter()
            .map(|&(j, c)| (j, sign * c))
            .collect();
        for &(k, v) in off {
            expr.extend(
                reduction.expression[nh + k]
                    .iter()
                    .map(|&(j, c)| (j, v * c)),
            );
        }
        let expr = merge_terms(expr);
        if let [(j, _)] = expr[..] {
            if let VariableKind::Plane { patches, .. } = &mut variables[j].kind {
                patches.push(p);
            }
        }
        patch_planes[p] = expr;
    }
    patch_planes
}

/// Every slot in the solve's unknowns: free roots are the free
/// coordinates (three pinned at their stage I value), the others expand
/// into reduced variables.
fn slot_rows(input: &AlignmentInput, classes: &Classes, reduction: &Reduction) -> SlotRows {
    let AlignmentInput { mesh, cut, map, .. } = *input;
    let n = 3 * cut.chart.vertex_count();
    let nh = classes.g0_roots.len();
    let found = &classes.found;
    let mut local_of_root = vec![usize::MAX; n];
    let pins = choose_pins(mesh, cut, found, &classes.role);
    let mut pinned_value = HashMap::new();
    for &(s, r) in &pins {
        // s = sign r + off, with off empty by choice of the pin.
        pinned_value.insert(r, found[s].1 * map[s / 3][s % 3]);
    }
    let mut locals = 0;
    for r in 0..n {
        if found[r].0 == r && classes.role[r] == Role::Free && !pinned_value.contains_key(&r) {
            local_of_root[r] = locals;
            locals += 1;
        }
    }
    let global_expr = |g0: usize| {
        reduction.expression[g0]
            .iter()
            .map(|&(j, c)| (locals + j, c))
    };
    let mut row_start = Vec::with_capacity(n + 1);
    let mut row_entries = Vec::new();
    let mut row_constant = vec![0.0; n];
    row_start.push(0);
    for s in 0..n {
        let (r, sign, off) = &found[s];
        let mut entries: Vec<(usize, f64)> = Vec::new();
        if local_of_root[*r] != usize::MAX {
            entries.push((local_of_root[*r], *sign));
        } else if let Some(v) = pinned_value.get(r) {
            row_constant[s] = sign * v;
        } else {
            entries.extend(global_expr(classes.g0_of_root[*r]).map(|(j, c)| (j, sign * c)));
        }
        for &(k, v) in off {
            entries.extend(global_expr(nh + k).map(|(j, c)| (j, v * c)));
        }
        row_entries.extend(merge_terms(entries));
        row_start.push(row_entries.len());
    }
    SlotRows {
        locals,
        row_start,
        row_entries,
        row_constant,
    }
}

impl AlignmentSystem {
    /// Eliminates the constraints, assembles the reduced energy and factors it.
    pub fn build(input: &AlignmentInput) -> Result<Self, StageError> {
        check_input(input)?;
        let mut relations = eliminate(input);
        let classes = classify(input, &mut relations);
        let reduction = reduce_globals(&classes, input.cut.patch_count);
        let mut variables = reduced_variables(&classes, &reduction);
        let patch_planes = patch_planes(input, &classes, &reduction, &mut variables);
        let rows = slot_rows(input, &classes, &reduction);
        let nh = classes.g0_roots.len();
        let translation_rows = (0..3 * input.cut.patch_count)
            .map(|k| reduction.expression[nh + k].clone())
            .collect();

        let n = rows.locals + reduction.free.len();
        let (entries, rhs) = assemble(
            input.mesh,
            &input.cut.chart,
            input.quaternions,
            &rows.row_start,
            &rows.row_entries,
            &rows.row_constant,
            n,
        );
        let factor = Factor::from_lower(n, entries)?;
        let mut unconstrained = rhs.clone();
        factor.solve_in_place(&mut unconstrained, 1);
        Ok(AlignmentSystem {
            chart_vertices: input.cut.chart.vertex_count(),
            locals: rows.locals,
            variables,
            row_start: rows.row_start,
            row_entries: rows.row_entries,
            row_constant: rows.row_constant,
            translation_rows,
            patch_planes,
            edge_constraints: relations.edge_constraints,
            factor,
            rhs,
            unconstrained,
            columns: HashMap::new(),
        })
    }

    /// The reduced variables (planes, edge lines, translations) quantization rounds.
    pub fn variables(&self) -> &[ReducedVariable] {
        &self.variables
    }

    /// Number of free (unconstrained) vertex coordinates.
    pub fn free_coordinates(&self) -> usize {
        self.locals
    }

    /// Per patch, its plane coordinate as `(variable, coefficient)` over [`Self::variables`].
    pub fn patch_planes(&self) -> &[Vec<(usize, f64)>] {
        &self.patch_planes
    }

    /// Per translation component (3 per cut patch), its expression over [`Self::variables`].
    pub fn translation_expressions(&self) -> &[Vec<(usize, f64)>] {
        &self.translation_rows
    }

    /// The eq. 8 constraints imposed.
    pub fn edge_constraints(&self) -> &[EdgeConstraint] {
        &self.edge_constraints
    }

    /// The factor of the reduced matrix, for callers solving with their own
    /// right-hand sides (quantization works on its variable block).
    pub fn factor(&self) -> &Factor {
        &self.factor
    }

    /// Coordinate `k` of chart vertex `c` as `(constant, entries)`, each entry
    /// `(unknown, coefficient)` over [`AlignmentSolution::values`].
    pub fn slot_expression(&self, c: usize, k: usize) -> (f64, &[(usize, f64)]) {
        let s = 3 * c + k;
        (
            self.row_constant[s],
            &self.row_entries[self.row_start[s]..self.row_start[s + 1]],
        )
    }

    /// The exact minimizer with the reduced variables in `fixed`
    /// (`(index into variables, value)`) held at the given values.
    pub fn solve(&mut self, fixed: &[(usize, f64)]) -> Result<AlignmentSolution, StageError> {
        let n = self.factor.n();
        let mut seen = std::collections::HashSet::new();
        for &(j, v) in fixed {
            if j >= self.variables.len() || !v.is_finite() || !seen.insert(j) {
                return Err(StageError::invalid_parameter(format!(
                    "cannot fix reduced variable {j} to {v}: there are {} variables, each fixed once to a finite value",
                    self.variables.len()
                )));
            }
        }
        let idx: Vec<usize> = fixed.iter().map(|&(j, _)| self.locals + j).collect();
        for &i in &idx {
            if !self.columns.contains_key(&i) {
                let mut e = vec![0.0; n];
                e[i] = 1.0;
                self.factor.solve_in_place(&mut e, 1);
                self.columns.insert(i, e);
            }
        }
        let mut y = self.unconstrained.clone();
        if !idx.is_empty() {
            let m = idx.len();
            let s = DMatrix::from_fn(m, m, |a, b| self.columns[&idx[b]][idx[a]]);
            let r = DVector::from_fn(m, |a, _| fixed[a].1 - y[idx[a]]);
            let lambda = match s.clone().cholesky() {
                Some(ch) => ch.solve(&r),
                None => s.lu().solve(&r).ok_or_else(|| {
                    StageError::Failed("the fixed reduced variables are not independent".into())
                })?,
            };
            for (b, &i) in idx.iter().enumerate() {
                let col = &self.columns[&i];
                for (yk, ck) in y.iter_mut().zip(col) {
                    *yk += lambda[b] * ck;
                }
            }
            for (a, &i) in idx.iter().enumerate() {
                y[i] = fixed[a].1;
            }
        }
        Ok(AlignmentSolution { values: y })
    }

    /// The values of the reduced variables in `solution`.
    pub fn variable_values(&self, solution: &AlignmentSolution) -> Vec<f64> {
        solution.values[self.locals..].to_vec()
    }

    /// f at every chart vertex.
    pub fn map(&self, solution: &AlignmentSolution) -> Vec<Vec3> {
        (0..self.chart_vertices)
            .map(|c| Vec3::from_fn(|k, _| self.slot_value(3 * c + k, &solution.values)))
            .collect()
    }

    /// The translation of each cut patch.
    pub fn translations(&self, solution: &AlignmentSolution) -> Vec<Vec3> {
        let g = &solution.values[self.locals..];
        let value = |row: &Vec<(usize, f64)>| row.iter().map(|&(j, c)| c * g[j]).sum::<f64>();
        self.translation_rows
            .chunks(3)
            .map(|t| Vec3::new(value(&t[0]), value(&t[1]), value(&t[2])))
            .collect()
    }

    /// The reduced energy's right-hand side (for diagnostics and tests).
    pub fn rhs(&self) -> &[f64] {
        &self.rhs
    }

    fn slot_value(&self, s: usize, y: &[f64]) -> f64 {
        let entries = &self.row_entries[self.row_start[s]..self.row_start[s + 1]];
        self.row_constant[s] + entries.iter().map(|&(j, c)| c * y[j]).sum::<f64>()
    }
}

/// Sums repeated indices and drops zeros.
fn merge_terms(mut terms: Vec<(usize, f64)>) -> Vec<(usize, f64)> {
    terms.sort_by_key(|t| t.0);
    let mut out: Vec<(usize, f64)> = Vec::with_capacity(terms.len());
    for (j, c) in terms {
        match out.last_mut() {
            Some(last) if last.0 == j => last.1 += c,
            _ => out.push((j, c)),
        }
    }
    out.retain(|t| t.1 != 0.0);
    out
}

/// Three slots, one per coordinate, whose class is free and which carry no
/// translation: preferably the three coordinates of one interior chart
/// vertex off the cut. Returns `(slot, root)` pairs.
fn choose_pins(
    mesh: &TetMesh,
    cut: &Cut,
    found: &[(usize, f64, Lin)],
    role: &[Role],
) -> Vec<(usize, usize)> {
    let conn = mesh.conn();
    let nc = cut.chart.vertex_count();
    let ok = |s: usize| role[found[s].0] == Role::Free && found[s].2.is_empty();
    let interior = (0..nc).find(|&c| {
        !conn.vertex_on_boundary[cut.chart.vertex_origin[c]] && (0..3).all(|k| ok(3 * c + k))
    });
    if let Some(c) = interior {
        return (0..3).map(|k| (3 * c + k, found[3 * c + k].0)).collect();
    }
    let mut pins: Vec<(usize, usize)> = Vec::new();
    for k in 0..3 {
        if let Some(c) =
            (0..nc).find(|&c| ok(3 * c + k) && !pins.iter().any(|p| p.1 == found[3 * c + k].0))
        {
            pins.push((3 * c + k, found[3 * c + k].0));
        }
    }
    pins
}

/// Lower-triangle entries of P^T (L x I3) P and the right-hand side
/// P^T (G^T V R - (L x I3) c) for the slot rows P (with constants c), where L
/// is the chart's scalar stiffness matrix, the same for every coordinate.
///
/// Why L first: assembled per tet and coordinate, the reduced entries are
/// about 30 per tet before their sum (31M at 1M tets, 0.75 GB); L has 10
/// per tet, summed to about 8 per chart vertex, and the reduced entries
/// are then made once per summed entry of L.
fn assemble(
    mesh: &TetMesh,
    chart: &polycube_pipeline::Chart,
    quaternions: &[[f64; 4]],
    row_start: &[usize],
    row_entries: &[(usize, f64)],
    row_constant: &[f64],
    n: usize,
) -> (Vec<(usize, usize, f64)>, Vec<f64>) {
    let mut stiffness: Vec<(usize, usize, f64)> = Vec::with_capacity(mesh.tet_count() * 10);
    let mut rhs = vec![0.0; n];
    let row = |s: usize| &row_entries[row_start[s]..row_start[s + 1]];
    let p = mesh.positions();
    for (t, tet) in mesh.tets().iter().enumerate() {
        let x = tet.map(|v| p[v]);
        let d = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
        let vol = d.determinant() / 6.0;
        let Some(inv) = d.try_inverse() else { continue };
        let mut g = [Vec3::zeros(); 4];
        for i in 0..3 {
            g[i + 1] = inv.row(i).transpose();
        }
        g[0] = -(g[1] + g[2] + g[3]);
        let r = quaternion_matrix(&quaternions[t]);
        let mut stiff = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                stiff[i][j] = vol * g[i].dot(&g[j]);
            }
        }
        let vertices = chart.tet_vertices[t];
        for i in 0..4 {
            for j in 0..=i {
                let (a, b) = (vertices[i], vertices[j]);
                stiffness.push((a.max(b), a.min(b), stiff[i][j]));
            }
        }
        for k in 0..3 {
            let rk = r.row(k).transpose();
            let slots = vertices.map(|c| 3 * c + k);
            for i in 0..4 {
                let load = vol * g[i].dot(&rk)
                    - (0..4)
                        .map(|j| stiff[i][j] * row_constant[slots[j]])
                        .sum::<f64>();
                for &(a, ca) in row(slots[i]) {
                    rhs[a] += ca * load;
                }
            }
        }
    }
    sum_repeated(&mut stiffness);
    stiffness.shrink_to_fit();
    let mut entries = Vec::with_capacity(3 * stiffness.len());
    for &(ci, cj, v) in &stiffness {
        for k in 0..3 {
            let (si, sj) = (row(3 * ci + k), row(3 * cj + k));
            for &(a, ca) in si {
                for &(b, cb) in sj {
                    let w = v * ca * cb;
                    if ci == cj {
                        // A diagonal entry of L: the pair (a, b) and its
                        // mirror (b, a) both come from it; keep the lower.
                        if a >= b {
                            entries.push((a, b, w));
                        }
                    } else if a == b {
                        // L_ij and L_ji both land on (a, a).
                        entries.push((a, a, 2.0 * w));
                    } else {
                        entries.push((a.max(b), a.min(b), w));
                    }
                }
            }
        }
    }
    (entries, rhs)
}

/// Translation components are laid out `3 * cut_patch + component`; this is
/// the expression of one in terms of the reduced variables' values `g`.
pub fn evaluate(expression: &[(usize, f64)], g: &[f64]) -> f64 {
    expression.iter().map(|&(j, c)| c * g[j]).sum()
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    /// The reduced matrix assembled tet by tet and coordinate by coordinate
    /// (the definition: every pair of slot terms of every tet), summed.
    fn assemble_per_tet(
        mesh: &TetMesh,
        chart: &polycube_pipeline::Chart,
        rows: &SlotRows,
    ) -> BTreeMap<(usize, usize), f64> {
        let row = |s: usize| &rows.row_entries[rows.row_start[s]..rows.row_start[s + 1]];
        let p = mesh.positions();
        let mut sum = BTreeMap::new();
        for (t, tet) in mesh.tets().iter().enumerate() {
            let x = tet.map(|v| p[v]);
            let d = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
            let Some(inv) = d.try_inverse() else { continue };
            let vol = d.determinant() / 6.0;
            let mut g = [Vec3::zeros(); 4];
            for i in 0..3 {
                g[i + 1] = inv.row(i).transpose();
            }
            g[0] = -(g[1] + g[2] + g[3]);
            for k in 0..3 {
                let slots = chart.tet_vertices[t].map(|c| 3 * c + k);
                for i in 0..4 {
                    for j in 0..4 {
                        for &(a, ca) in row(slots[i]) {
                            for &(b, cb) in row(slots[j]) {
                                if a >= b {
                                    *sum.entry((a, b)).or_insert(0.0) +=
                                        vol * g[i].dot(&g[j]) * ca * cb;
                                }
                            }
                        }
                    }
                }
            }
        }
        sum
    }

    #[test]
    fn the_reduced_matrix_is_the_per_tet_sum() {
        // The extrinsic torus: cut patches, so slots carry translations and
        // several terms, and seams rotate coordinates into each other.
        let Some(state) = crate::tests::extrinsic_state("torus.mesh") else {
            return;
        };
        let result = crate::stage::hard_align(
            &state,
            &crate::stage::HardAlignOptions {
                resolve_field: false,
                trial_repair: false,
                ..Default::default()
            },
            &|| Ok(()),
        )
        .expect("stage II runs");
        let mesh = state.mesh.mesh();
        let cut = state.cut.as_deref().expect("a cut");
        let rotations = &result.rounded.rotations;
        let graph = BoundaryGraph::build(mesh, Some(cut), rotations).expect("a graph");
        let patches = crate::patches::find_patches(mesh, cut, &graph, rotations, &result.labels);
        let quaternions = vec![[1.0, 0.0, 0.0, 0.0]; mesh.tet_count()];
        let map = cut.chart.identity_map(mesh.positions());
        let input = AlignmentInput {
            mesh,
            cut,
            labels: &result.labels,
            patch_of: &patches.patch_of,
            patch_count: patches.count(),
            rotations,
            quaternions: &quaternions,
            map: &map,
            graph: &graph,
        };
        let mut relations = eliminate(&input);
        let classes = classify(&input, &mut relations);
        let reduction = reduce_globals(&classes, cut.patch_count);
        let rows = slot_rows(&input, &classes, &reduction);
        let n = rows.locals + reduction.free.len();
        let several = (0..rows.row_start.len() - 1)
            .filter(|&s| rows.row_start[s + 1] - rows.row_start[s] > 1)
            .count();
        assert!(several > 0, "some slot has several terms");
        let (mut entries, _) = assemble(
            mesh,
            &cut.chart,
            &quaternions,
            &rows.row_start,
            &rows.row_entries,
            &rows.row_constant,
            n,
        );
        sum_repeated(&mut entries);
        let want = assemble_per_tet(mesh, &cut.chart, &rows);
        let scale = want.values().fold(0.0f64, |m, v| m.max(v.abs()));
        let got: BTreeMap<(usize, usize), f64> =
            entries.iter().map(|&(r, c, v)| ((r, c), v)).collect();
        for (key, &w) in &want {
            let g = got.get(key).copied().unwrap_or(0.0);
            assert!((g - w).abs() <= 1e-12 * scale, "entry {key:?}: {g} for {w}");
        }
        for (key, &g) in &got {
            assert!(
                want.contains_key(key) || g.abs() <= 1e-12 * scale,
                "extra entry {key:?}"
            );
        }
    }
}
