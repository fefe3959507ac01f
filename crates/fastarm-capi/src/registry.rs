//! The core's registry through the C ABI: the names a config takes, so that a C program lists
//! and checks them from the library itself, never from a list of its own.

use std::ffi::{CString, c_char};
use std::sync::OnceLock;

use fastarm_core::control::registry::ControllerKind;
use fastarm_core::estimate::registry::FORMULATIONS;
use fastarm_core::estimate::{FilterKind, Initialisation, RepairPolicy};
use fastarm_core::sim::fivebar_closed_loop::{FiveBarControllerKind, FiveBarStateSourceKind};
use fastarm_core::sim::par2_closed_loop::VelocitySource;

/// Every name, NUL-terminated, made once.
struct Names {
    filters: Vec<CString>,
    filter_descriptions: Vec<CString>,
    formulations: Vec<CString>,
    repairs: Vec<CString>,
    initialisations: Vec<CString>,
    controllers: Vec<CString>,
    velocity_sources: Vec<CString>,
    fivebar_controllers: Vec<CString>,
    fivebar_state_sources: Vec<CString>,
}

fn c_strings<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<CString> {
    names.into_iter().map(|name| CString::new(name).unwrap_or_default()).collect()
}

fn names() -> &'static Names {
    static NAMES: OnceLock<Names> = OnceLock::new();
    NAMES.get_or_init(|| Names {
        filters: c_strings(FilterKind::ALL.map(FilterKind::name)),
        filter_descriptions: c_strings(FilterKind::ALL.map(FilterKind::description)),
        // The C estimator takes the paper's four measurements per step.
        formulations: c_strings(
            FORMULATIONS
                .iter()
                .filter(|f| f.measurements == crate::fivebar_estimator::FASTARM_FIVEBAR_MEASUREMENTS)
                .map(|f| f.name),
        ),
        repairs: c_strings(RepairPolicy::NAMES),
        initialisations: c_strings(Initialisation::ALL.map(Initialisation::name)),
        controllers: c_strings(ControllerKind::ALL.map(ControllerKind::name)),
        velocity_sources: c_strings(VelocitySource::ALL.map(VelocitySource::name)),
        fivebar_controllers: c_strings(FiveBarControllerKind::ALL.map(FiveBarControllerKind::name)),
        fivebar_state_sources: c_strings(FiveBarStateSourceKind::ALL.map(FiveBarStateSourceKind::name)),
    })
}

/// The name at `index`, or NULL past the end.
fn nth(list: &[CString], index: usize) -> *const c_char {
    list.get(index).map_or(std::ptr::null(), |name| name.as_ptr())
}

/// The name of filter `index` (0, 1, …) as `filter` of a config takes it (`ekf`, `ukf`,
/// `ukf-additive`, `iekf`, `sr-ukf`, `sr-ukf-additive`), or NULL past the last. The string is
/// static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_filter_name(index: usize) -> *const c_char {
    nth(&names().filters, index)
}

/// One line on filter `index`, or NULL past the last. Static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_filter_description(index: usize) -> *const c_char {
    nth(&names().filter_descriptions, index)
}

/// The name of five-bar formulation `index` (`paper`, `consistent`), or NULL past the last.
/// Static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_formulation_name(index: usize) -> *const c_char {
    nth(&names().formulations, index)
}

/// The name of repair policy `index` (`error`, `jitter`, `clamp`, `nearest`), or NULL past the
/// last. Static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_repair_name(index: usize) -> *const c_char {
    nth(&names().repairs, index)
}

/// The name of initialisation `index` (`paper`: x0 as given; `first-measurement`), or NULL
/// past the last. Static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_initialisation_name(index: usize) -> *const c_char {
    nth(&names().initialisations, index)
}

/// The name of PAR2 controller `index` (`pd`, `dm`, `dm_table2`), or NULL past the last.
/// Static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_controller_name(index: usize) -> *const c_char {
    nth(&names().controllers, index)
}

/// The name of PAR2 velocity source `index` (`model-based`, `linear`, `exact`), or NULL past
/// the last. Static; do not free it. A controller takes the observers only.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_velocity_source_name(index: usize) -> *const c_char {
    nth(&names().velocity_sources, index)
}

/// The name of five-bar tracking controller `index` (`feedback-linearization`, ...), or NULL
/// past the last. Static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_fivebar_controller_name(index: usize) -> *const c_char {
    nth(&names().fivebar_controllers, index)
}

/// The name of five-bar state source `index` (`true`, `ekf`, `ukf`), or NULL past the last. A
/// controller takes the filters only. Static; do not free it.
#[unsafe(no_mangle)]
pub extern "C" fn fastarm_fivebar_state_source_name(index: usize) -> *const c_char {
    nth(&names().fivebar_state_sources, index)
}
