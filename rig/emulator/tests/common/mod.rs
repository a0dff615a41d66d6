//! What the emulator's integration tests share: the shipped TAYLRoACH twin
//! at a seed.

use rig_emulator::TwinConfig;
use rig_wire::Layout;
use std::path::Path;

/// The twin of `fixtures/robots/taylroach.toml` with seed `seed`.
pub fn twin_config(seed: u64) -> TwinConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/robots/taylroach.toml");
    let robot = rig_campaign::load_robot(&path, None).unwrap();
    let mut c = TwinConfig::new(
        robot.params,
        robot.twin,
        Layout::builtin("taylroach-v1").unwrap(),
    );
    c.seed = seed;
    c
}
