//! Probabilistic Triangulation (Jiang, Hu, Xia, ICCV 2023), as BRIEF §2 settles it.

pub mod distribution;
pub mod likelihood;
pub mod proposal;
