//! `rover slam LOG --out MAP.yaml [--poses POSES.txt] [--png OUT] [--json]`.

use crate::cli::Outcome;
use std::path::PathBuf;

pub struct SlamArgs {
    pub log: PathBuf,
    pub out: Option<PathBuf>,
    pub poses: Option<PathBuf>,
    pub png: Option<PathBuf>,
    pub json: bool,
}

pub fn run_log(args: SlamArgs) -> Outcome {
    eprintln!(
        "error: {}: SLAM on recorded logs is not available yet",
        args.log.display()
    );
    Outcome::IoError
}
