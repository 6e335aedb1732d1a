//! # fortune-lab
//!
//! The FORTUNE evaluation, as a library the `fortune` command line calls:
//!
//! * [`experiment`]: the `offline` and `paper` suites (results.csv,
//!   results.md, figures);
//! * [`figures`]: the paper's figures drawn with plotters (PNG and SVG);
//! * [`forecast`]: Module A on the test split (`fortune forecast eval`) and
//!   the Fig. 2 plot of one series-day;
//! * [`planning`]: which Type-II windows the offline planners see;
//! * [`report`]: the typed JSON reports of every command (`--json`);
//! * [`inputs`]: reading and writing the files of all of the above;
//! * [`seed`]: the independent random streams of one experiment seed.
//!
//! Errors: one enum per operation. Every message is complete on its own
//! (it includes its cause), so a caller prints the top-level message; the
//! causes are not also exposed as `source()`, which would print them twice.
//! [`UserError::is_bad_input`] tells the user's mistakes (exit code 2 of the
//! command line) from internal failures.

pub mod closed_loop;
pub mod experiment;
pub mod figures;
pub mod forecast;
pub mod inputs;
pub mod planning;
pub mod report;
pub use fortune_model::seed;
pub mod uncertainty;

/// Whether an error is the user's (a bad file, flag or environment) rather
/// than an internal failure.
pub trait UserError: std::error::Error {
    fn is_bad_input(&self) -> bool;
}
