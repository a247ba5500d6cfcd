//! Probabilistic Triangulation (Jiang, Hu, Xia, ICCV 2023), as BRIEF §2 settles it.

pub mod ambiguity;
pub mod distribution;
pub mod likelihood;
pub mod ln;
pub mod proposal;
pub mod sampler;
pub mod search;
pub mod volume;

pub use sampler::{run_pt, run_pt_from, Init, Output, ProposalKind, PtOptions, PtResult, StageTimes, Strategy};
