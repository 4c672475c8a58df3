//! What a run's files say, for every verb that reads them (`sil run`, `overlay`, the
//! campaign's judge): it reads what the launcher's runs wrote, and starts nothing.
//!
//! - [`telemetry`]: reading `telemetry.csv` by header name, column units, plot
//!   decimation;
//! - [`plots`]: `separation.svg` and `dipole.svg` of a run and of an overlay;
//! - [`nav`]: a run's navigation figures (`estimate.csv` against the truth), its
//!   summary keys and plots.

pub mod nav;
pub mod plots;
pub mod telemetry;
