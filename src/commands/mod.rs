//! The work behind the CLI verbs, one module per verb (`main.rs` only parses arguments): load
//! the task, run, write the outputs ([`crate::output`]) and return the summaries the JSON
//! output and the tables print.

pub mod check;
pub mod client;
pub mod dynamics;
pub mod identify;
pub mod plan;
pub mod serve;
pub mod simulate;
pub mod tune;
