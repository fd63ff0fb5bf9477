//! # sensitivity
//!
//! Global sensitivity analysis for gearsim studies, pure numerics (no I/O): what the `sobol`
//! and `morris` design kinds of a sweep sample, and the indices `gearsim sensitivity`
//! computes from the dataset's outputs.
//!
//! In order of use:
//! 1. [`sequence::SobolSequence`]: the Sobol' sequence on Joe and Kuo's direction numbers,
//!    scrambled (linear matrix scramble and digital shift), any point from its number.
//! 2. [`saltelli::Sample`]: Saltelli's A, B, AB and BA matrices on it, laid out base point by
//!    base point (`N (k + 2)` rows, `N (2k + 2)` with second order), for `k` factor groups;
//!    [`morris::Design`]: `r` Morris trajectories on a `p`-level grid. Both give any row in
//!    the unit hypercube from its number; the caller maps it through the factors'
//!    distributions ([`normal`] has the truncated normal's quantile).
//! 3. [`indices::sobol_indices`]: first-order (Saltelli 2010), total (Jansen 1999) and
//!    second-order (Saltelli 2002) indices; [`morris::morris_indices`]: mu*, mu and sigma.
//!    Both with percentile bootstrap intervals and a convergence flag
//!    ([`indices::Options`]); a block (base point or trajectory) with a missing output is
//!    dropped whole and counted.
//!
//! [`functions`] holds the Ishigami and G test functions with their analytic indices.

mod directions;
pub mod functions;
pub mod indices;
pub mod morris;
pub mod normal;
pub mod saltelli;
pub mod sequence;

pub use indices::{Estimate, Options, SobolIndices, sobol_indices};
pub use morris::{MorrisIndices, morris_indices};

/// What is wrong with a design or an analysis request; the message names the value and what
/// is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensitivityError {
    /// More dimensions than the direction numbers hold.
    #[error(
        "{dims} dimensions: the Sobol' sequence here has 1 to {max} (a `sobol` design uses 2 per factor)"
    )]
    Dimensions {
        /// Asked for.
        dims: usize,
        /// The most there are.
        max: usize,
    },
    /// A base-point count that is not a power of two of at least 2.
    #[error(
        "N = {n} base points: give a power of two from 2 to 2^32 (the Sobol' sequence is balanced on 2^m points)"
    )]
    BasePoints {
        /// Asked for.
        n: u64,
    },
    /// Too few Morris trajectories.
    #[error("r = {r} trajectories: give at least 2 (sigma needs two effects)")]
    Trajectories {
        /// Asked for.
        r: u64,
    },
    /// Morris levels that are not even.
    #[error(
        "levels = {levels}: give an even number of at least 2 (the step p / (2 (p - 1)) must land on the grid)"
    )]
    Levels {
        /// Asked for.
        levels: u32,
    },
    /// No factors.
    #[error("no factors: give at least one")]
    NoFactors,
    /// A group number with no factor.
    #[error("group {group} has no factor: groups are numbered 0 to k - 1, each used")]
    EmptyGroup {
        /// The unused group.
        group: usize,
    },
    /// An output vector of the wrong length.
    #[error("{got} outputs for a design of {want} rows")]
    Outputs {
        /// Given.
        got: u64,
        /// The design's rows.
        want: u64,
    },
    /// An analysis setting out of range.
    #[error("{name} = {value}: must be {allowed}")]
    Option {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}
