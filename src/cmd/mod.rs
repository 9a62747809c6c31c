//! One module per subcommand, plus the pieces they share.

pub mod account;
pub mod analyze;
pub mod bridge;
pub mod common;
pub mod deploy;
pub mod monitor;
pub mod ns_info;
pub mod process;
pub mod replay;
pub mod rt_check;
pub mod run;
pub mod sim;
pub mod soak;
pub mod status;
pub mod sweep;
