//! rover's motor board (`docs/board-protocol.md`): the protocol's bytes,
//! the host's driver, and an emulator of the board for `rover sim-device`.

pub mod driver;
pub mod emulator;
pub mod protocol;
