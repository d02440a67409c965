//! Not written yet: replaced by the module's owner.
fn main() {}
