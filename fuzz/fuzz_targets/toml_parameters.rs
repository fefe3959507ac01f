//! `fastarm_core::parameters::from_toml` on arbitrary text, for the five-bar and the PAR2
//! parameter sets: it returns a value or an error, never panics, and whatever it accepts is a
//! valid set from which the model can be built and evaluated.
#![no_main]

use fastarm_core::models::fivebar::{FiveBar, FiveBarParameters};
use fastarm_core::models::par2::Par2Parameters;
use fastarm_core::models::par2::dynamics::Par2Plant;
use fastarm_core::parameters::{ParameterSet, from_toml};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(parameters) = from_toml(&FiveBarParameters::default(), text) {
        if let Err(error) = parameters.validate() {
            panic!("from_toml accepted a five-bar set that does not validate: {error}");
        }
        let robot = FiveBar::new(parameters).expect("a validated five-bar set builds the model");
        let _ = robot.energy(&[0.1, 0.2, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0]);
    }
    if let Ok(parameters) = from_toml(&Par2Parameters::default(), text) {
        if let Err(error) = parameters.validate() {
            panic!("from_toml accepted a PAR2 set that does not validate: {error}");
        }
        // The geometry may still be refused (a geometry error), but it must not panic.
        let _ = Par2Plant::new(parameters);
    }
});
