//! Greedy mixed-integer rounding of the reduced variables (Sec. 8, after
//! Bommes et al. 2010): repeatedly fix the variable nearest an allowed
//! integer, re-solve the rest, until every integral variable is fixed.
//!
//! "Allowed" is the robustness beyond the paper: the integers between the
//! bounds [`crate::feasible_bounds`] propagates from the variables already
//! fixed through the order constraints, so a plane is never rounded onto
//! (or past) a plane it must stay one unit from. Variables already at an
//! allowed integer after a re-solve are fixed in the same round, which
//! changes nothing in the result (fixing a variable at its free optimum
//! leaves the minimizer where it is) and saves the rounds.

use polycube_pipeline::StageError;

use crate::feasible_bounds::FeasibleBounds;
use crate::fixed_solve::FixedSolve;
use crate::order_constraints::OrderConstraint;
use crate::variable_block::VariableBlock;

/// Distance to an integer (grid units) below which a variable counts as integral.
pub const INTEGRAL: f64 = 1e-6;

/// What the rounding did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoundingStats {
    /// Variables fixed in each round.
    pub fixed_per_round: Vec<usize>,
    /// Largest distance from a variable's value to the integer it was fixed to.
    pub max_jump: f64,
    /// Variables fixed to an integer other than their nearest one because
    /// the order constraints forbade it.
    pub pushed: usize,
    /// Empty intervals met (0 unless walls across cuts conflict).
    pub conflicts: usize,
}

/// Fixes every variable with `integral[j]` to an integer by greedy
/// rounding; `cancelled` is polled every round.
pub fn greedy_round<'a>(
    block: &'a VariableBlock,
    unit: f64,
    default_gauge: [f64; 3],
    integral: &[bool],
    constraints: &[OrderConstraint],
    cancelled: &dyn Fn() -> Result<(), StageError>,
) -> Result<(FixedSolve<'a>, RoundingStats), StageError> {
    let mut solve = FixedSolve::new(block, unit, default_gauge);
    let mut bounds = FeasibleBounds::new(block.len(), constraints);
    let mut stats = RoundingStats::default();
    let mut left: Vec<usize> = (0..block.len()).filter(|&j| integral[j]).collect();
    while !left.is_empty() {
        cancelled()?;
        let g = solve.values();
        let mut order: Vec<(f64, usize)> = left
            .iter()
            .map(|&j| ((g[j] - bounds.nearest(j, g[j])).abs(), j))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        // Those already integral first (fixing them moves nothing), then the
        // nearest of the rest, after which the others must be re-solved.
        let mut fixed = 0;
        for &(_, j) in &order {
            // Bounds tighten as this round fixes variables: re-read them.
            let target = bounds.nearest(j, g[j]);
            let distance = (g[j] - target).abs();
            if (g[j].round() - target).abs() > 0.5 {
                stats.pushed += 1;
            }
            stats.max_jump = stats.max_jump.max(distance);
            solve.fix(j, target)?;
            bounds.fix(j, target);
            fixed += 1;
            if distance >= INTEGRAL {
                break;
            }
        }
        stats.fixed_per_round.push(fixed);
        left.retain(|&j| !solve.is_fixed(j));
    }
    stats.conflicts = bounds.conflicts;
    Ok((solve, stats))
}
