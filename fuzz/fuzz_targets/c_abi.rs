//! The five-bar estimator's C functions, called through the `fastarm` (capi) crate's extern
//! functions with fuzzer-chosen configs (registry names or NULL, α, β, κ, gate, arrays of any length up to the
//! buffer this target owns, NULL pointers), and a sequence of calls (step with any time,
//! values and lengths, read, reset). Checked: no call panics (libfuzzer-sys aborts on any
//! panic, even one the boundary would catch) or returns FASTARM_STATUS_PANIC; a failed step
//! leaves the estimate unchanged; an OK read has non-negative standard deviations.
#![no_main]

use std::ptr;

use arbitrary::Arbitrary;
use fastarm::{
    FastarmFiveBarEstimate, FastarmFiveBarEstimator, FastarmFiveBarEstimatorConfig, FastarmStatus, fastarm_filter_name,
    fastarm_fivebar_estimator_create, fastarm_fivebar_estimator_default_config, fastarm_fivebar_estimator_destroy,
    fastarm_fivebar_estimator_read, fastarm_fivebar_estimator_reset, fastarm_fivebar_estimator_step,
    fastarm_formulation_name, fastarm_last_error_message, fastarm_repair_name,
};
use libfuzzer_sys::fuzz_target;

/// A number: raw bits (any NaN, Inf, subnormal, huge) or a value the filter handles.
#[derive(Arbitrary, Debug, Clone, Copy)]
enum Number {
    Bits(u64),
    Small(i8),
    Scaled(i8, i8),
    Special(u8),
}

impl Number {
    fn value(self) -> f64 {
        match self {
            Number::Bits(bits) => f64::from_bits(bits),
            Number::Small(v) => f64::from(v) / 16.0,
            Number::Scaled(m, e) => f64::from(m) * 10f64.powi(i32::from(e) / 4),
            Number::Special(k) => {
                const SPECIAL: [f64; 12] = [
                    0.0,
                    -0.0,
                    1.0,
                    -1.0,
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::MAX,
                    f64::MIN_POSITIVE,
                    1e-300,
                    1e300,
                    0.001,
                ];
                SPECIAL[usize::from(k) % SPECIAL.len()]
            }
        }
    }
}

/// An array of the config: NULL, or a buffer we own with a claimed length up to its size.
#[derive(Arbitrary, Debug)]
enum Array {
    Null,
    /// A diagonal matrix of `n` x `n` (or a vector of `n`), values cycled, claimed length
    /// exact; `n` is the size the formulation expects unless `other` is given.
    Diagonal {
        other: Option<u8>,
        values: Vec<Number>,
    },
    /// Raw values; the claimed length is `claimed`, at most the buffer's length.
    Raw {
        values: Vec<Number>,
        claimed: u16,
    },
}

struct Owned {
    buffer: Vec<f64>,
    claimed: usize,
    null: bool,
}

impl Array {
    fn materialise(&self, vector: bool, size: usize) -> Owned {
        match self {
            Array::Null => Owned { buffer: Vec::new(), claimed: 0, null: true },
            Array::Diagonal { other, values } => {
                let n = other.map_or(size, |n| usize::from(n % 14));
                let pick = |i: usize| values.get(i % values.len().max(1)).map_or(1.0, |v| v.value());
                let buffer = if vector {
                    (0..n).map(pick).collect()
                } else {
                    let mut m = vec![0.0; n * n];
                    for i in 0..n {
                        m[i * n + i] = pick(i);
                    }
                    m
                };
                Owned { claimed: buffer.len(), buffer, null: false }
            }
            Array::Raw { values, claimed } => {
                let buffer: Vec<f64> = values.iter().take(160).map(|v| v.value()).collect();
                Owned { claimed: usize::from(*claimed).min(buffer.len()), buffer, null: false }
            }
        }
    }
}

impl Owned {
    fn pointer(&self) -> *const f64 {
        if self.null { ptr::null() } else { self.buffer.as_ptr() }
    }
}

#[derive(Arbitrary, Debug)]
struct Config {
    null_config: bool,
    null_out: bool,
    filter: u8,
    formulation: u8,
    repair: u8,
    alpha: Option<Number>,
    beta: Option<Number>,
    kappa: Option<Number>,
    gate: Option<Number>,
    initial_state: Option<Array>,
    initial_covariance: Option<Array>,
    process_noise: Option<Array>,
    measurement_noise: Option<Array>,
}

#[derive(Arbitrary, Debug)]
enum Time {
    After(u16),
    Absolute(Number),
}

#[derive(Arbitrary, Debug)]
enum Call {
    Step {
        time: Time,
        measurement: [Option<Number>; 4],
        input: [Option<Number>; 2],
        measurement_len: u8,
        input_len: u8,
        null_estimator: bool,
        null_measurement: bool,
        null_input: bool,
    },
    Read {
        null_out: bool,
    },
    Reset,
}

#[derive(Arbitrary, Debug)]
struct Session {
    config: Config,
    calls: Vec<Call>,
}

fn no_panic(status: FastarmStatus, what: &str) -> FastarmStatus {
    if status == FastarmStatus::Panic {
        // SAFETY: the library returns a valid NUL-terminated string.
        let message = unsafe { std::ffi::CStr::from_ptr(fastarm_last_error_message()) };
        panic!("{what} returned FASTARM_STATUS_PANIC: {message:?}");
    }
    status
}

fn read(estimator: *mut FastarmFiveBarEstimator) -> (FastarmStatus, FastarmFiveBarEstimate) {
    let mut out = FastarmFiveBarEstimate::default();
    // SAFETY: a live handle and a writable struct.
    let status = no_panic(unsafe { fastarm_fivebar_estimator_read(estimator, &mut out) }, "read");
    (status, out)
}

fn bits(estimate: &FastarmFiveBarEstimate) -> Vec<u64> {
    let mut all = vec![estimate.time.to_bits(), estimate.normalised_innovation_squared.to_bits()];
    all.extend(estimate.mean.iter().chain(&estimate.standard_deviation).map(|v| v.to_bits()));
    all.extend([
        u64::from(estimate.rows_used),
        estimate.repairs,
        estimate.skipped_updates,
        estimate.rejected_components,
    ]);
    all.push(estimate.largest_correction.to_bits());
    all
}

fuzz_target!(|session: Session| {
    let c = &session.config;
    let mut config = std::mem::MaybeUninit::<FastarmFiveBarEstimatorConfig>::uninit();
    // SAFETY: a writable, properly aligned config.
    let status = unsafe { fastarm_fivebar_estimator_default_config(config.as_mut_ptr()) };
    assert_eq!(no_panic(status, "default_config"), FastarmStatus::Ok);
    // SAFETY: filled by default_config.
    let mut config = unsafe { config.assume_init() };
    // Registry names by index; one past the last gives NULL.
    config.filter = fastarm_filter_name(usize::from(c.filter % 7));
    config.formulation = fastarm_formulation_name(usize::from(c.formulation % 3));
    config.repair = fastarm_repair_name(usize::from(c.repair % 5));
    for (slot, value) in [
        (&mut config.alpha, c.alpha),
        (&mut config.beta, c.beta),
        (&mut config.kappa, c.kappa),
        (&mut config.innovation_gate, c.gate),
    ] {
        if let Some(v) = value {
            *slot = v.value();
        }
    }
    let states = if c.formulation % 3 == 0 { 12 } else { 8 };
    let materialise = |array: &Option<Array>, vector: bool, size: usize| {
        array.as_ref().unwrap_or(&Array::Null).materialise(vector, size)
    };
    let arrays = [
        materialise(&c.initial_state, true, states),
        materialise(&c.initial_covariance, false, states),
        materialise(&c.process_noise, false, states),
        materialise(&c.measurement_noise, false, 4),
    ];
    (config.initial_state, config.initial_state_len) = (arrays[0].pointer(), arrays[0].claimed);
    (config.initial_covariance, config.initial_covariance_len) = (arrays[1].pointer(), arrays[1].claimed);
    (config.process_noise, config.process_noise_len) = (arrays[2].pointer(), arrays[2].claimed);
    (config.measurement_noise, config.measurement_noise_len) = (arrays[3].pointer(), arrays[3].claimed);

    let mut estimator: *mut FastarmFiveBarEstimator = ptr::null_mut();
    let config_pointer: *const FastarmFiveBarEstimatorConfig = if c.null_config { ptr::null() } else { &config };
    let out_pointer: *mut *mut FastarmFiveBarEstimator = if c.null_out { ptr::null_mut() } else { &mut estimator };
    // SAFETY: every non-null array pointer has at least its claimed length.
    let status = no_panic(unsafe { fastarm_fivebar_estimator_create(config_pointer, out_pointer) }, "create");
    if c.null_config || c.null_out {
        assert_eq!(status, FastarmStatus::NullPointer);
    }
    if status != FastarmStatus::Ok {
        assert!(estimator.is_null(), "a failed create wrote a handle");
        return;
    }
    let mut last_time = 0.0f64;
    for call in session.calls.iter().take(48) {
        match call {
            Call::Step {
                time,
                measurement,
                input,
                measurement_len,
                input_len,
                null_estimator,
                null_measurement,
                null_input,
            } => {
                let time = match time {
                    Time::After(steps) => last_time + f64::from(*steps) * 1e-4,
                    Time::Absolute(number) => number.value(),
                };
                let z = measurement.map(|v| v.map_or(1.0, Number::value));
                let u = input.map(|v| v.map_or(2.0, Number::value));
                let (z_len, u_len) = (usize::from(*measurement_len % 5), usize::from(*input_len % 3));
                let before = read(estimator);
                // SAFETY: z and u hold 4 and 2 values, the lengths passed are at most that.
                let status = no_panic(
                    unsafe {
                        fastarm_fivebar_estimator_step(
                            if *null_estimator { ptr::null_mut() } else { estimator },
                            time,
                            if *null_measurement { ptr::null() } else { z.as_ptr() },
                            z_len,
                            if *null_input { ptr::null() } else { u.as_ptr() },
                            u_len,
                        )
                    },
                    "step",
                );
                if status == FastarmStatus::Ok {
                    last_time = time;
                } else {
                    let after = read(estimator);
                    assert_eq!(before.0, after.0, "a failed step changed whether the estimator can be read");
                    assert_eq!(bits(&before.1), bits(&after.1), "a failed step changed the estimate");
                }
            }
            Call::Read { null_out } => {
                if *null_out {
                    // SAFETY: a live handle; NULL out is what is tested.
                    let status =
                        no_panic(unsafe { fastarm_fivebar_estimator_read(estimator, ptr::null_mut()) }, "read");
                    assert_eq!(status, FastarmStatus::NullPointer);
                } else {
                    let (status, out) = read(estimator);
                    if status == FastarmStatus::Ok {
                        assert!(
                            out.standard_deviation.iter().all(|s| !(*s < 0.0)),
                            "negative standard deviation: {out:?}"
                        );
                    }
                }
            }
            Call::Reset => {
                // SAFETY: a live handle.
                assert_eq!(no_panic(unsafe { fastarm_fivebar_estimator_reset(estimator) }, "reset"), FastarmStatus::Ok);
                last_time = 0.0;
            }
        }
    }
    // SAFETY: created above, not used afterwards.
    unsafe { fastarm_fivebar_estimator_destroy(estimator) };
});
