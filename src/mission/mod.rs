//! The mission language: `parser` (text → `ast::Mission`), `check` (Ast + map
//! bundle + robot profile → `plan::Plan` or diagnostics), `summary` (a plan's
//! distance and time estimates), `fmt` (canonical text), `workspace` (where a
//! mission's paths may lead), `scaffold` (the text of `rover new mission`).

pub mod ast;
pub mod check;
pub mod fmt;
pub mod parser;
pub mod plan;
pub mod scaffold;
pub mod summary;
pub mod workspace;
