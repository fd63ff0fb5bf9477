//! # sweep
//!
//! Parameter sweeps over gearsim models: overnight defect and gap sensitivity studies whose
//! output feeds ML pipelines.
//!
//! In order of use:
//! 1. [`spec::Sweep::load`] reads a TOML spec (documented in `docs/sweeps.md`), resolves it
//!    against the base model and validates every case before anything runs; errors name file,
//!    line, field and what is allowed.
//! 2. [`design`] expands the design blocks (grid, zip, list, random, lhs, repeats) into a
//!    deterministic case list; [`design::case_seed`] gives each case its seed from
//!    `(master_seed, case_index)`, so results never depend on threads or shards.
//!    [`plan`] turns a case index into its resolved [`plan::CasePlan`] (settings, ids,
//!    labels) and, with its model, the facts its row depends on: the one place axis values
//!    become settings, checked against the dataset schema.
//! 3. [`runner::run`] runs one shard ([`runner::Shard`]) on a rayon pool; each finished case
//!    goes through a bounded channel to one writer thread that journals it at once and writes
//!    sorted Parquet parts ([`dataset`], layout in `docs/dataset.md`; [`dataset::DatasetDir`]
//!    owns the directory). A case that fails,
//!    diverges, panics or runs over its time limit is a row with its status.
//! 4. [`merge::merge`] checks that every case is present exactly once, digests the values in
//!    case order, optionally compacts the parts, and writes the final manifest.
//!
//! [`exec`] is the one place that runs the solver for a case; [`error`] holds the crate's error
//! types.

pub mod case_files;
pub mod compact;
pub mod dataset;
pub mod design;
pub mod error;
pub mod exec;
pub mod fault;
pub mod hash;
pub mod memory;
pub mod merge;
pub mod plan;
pub mod runner;
pub mod safe_io;
mod sorted;
pub mod spec;
pub mod table;
pub mod value;
pub mod verify;

/// The Arrow arrays the dataset's batches are made of, for readers of part files.
pub use arrow_array;
pub use dataset::Status;
pub use error::{SpecError, SweepError};
pub use merge::{MergeOptions, MergeReport, merge};
pub use runner::{DryRun, Progress, RunOptions, RunSummary, Shard, dry_run, run};
pub use spec::Sweep;
