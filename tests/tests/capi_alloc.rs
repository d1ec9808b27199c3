//! `softcatch_step` through the C ABI allocates nothing: a whole closed-loop catch of each
//! method on the fixture, every tick stepped through the ABI under the counting allocator, then
//! the safe hold after a bad input and its message. Creating the catcher may allocate (setup).
#![allow(unsafe_code)] // calling the ABI as C does

use softcatch::{
    SOFTCATCH_ABI_VERSION, SOFTCATCH_FAULT, SOFTCATCH_METHOD_FP_IC, SOFTCATCH_METHOD_VM_IC,
    SOFTCATCH_METHOD_VM_VIC, SOFTCATCH_OK, SOFTCATCH_ROBOT_PANDA, SoftcatchCatcher,
    SoftcatchConfig, SoftcatchOutput, c_input, softcatch_catcher_free, softcatch_catcher_new,
    softcatch_config_default, softcatch_fault_message, softcatch_step,
};
use softcatch_core::Vector7;
use softcatch_core::catcher::{ObjectObservation, TickInput};
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};
use softcatch_tests::alloc::count_allocations;

fn new_catcher(method: u32, plant: &PlantConfig) -> *mut SoftcatchCatcher {
    let mut c = std::mem::MaybeUninit::<SoftcatchConfig>::uninit();
    // SAFETY: a writable struct.
    assert_eq!(
        unsafe { softcatch_config_default(SOFTCATCH_ROBOT_PANDA, c.as_mut_ptr()) },
        0
    );
    // SAFETY: initialised above.
    let mut c = unsafe { c.assume_init() };
    c.method = method;
    c.plate_mass = plant.tool.contact_config().plate_mass;
    c.plate_com = plant.tool.contact_config().plate_com.into();
    let model = softcatch_host::sim::SHIPPED_MODEL.as_bytes();
    let mut catcher = std::ptr::null_mut();
    let mut error = [0 as std::ffi::c_char; 256];
    // SAFETY: valid pointers and lengths.
    let status = unsafe {
        softcatch_catcher_new(
            &c,
            model.as_ptr(),
            model.len(),
            &mut catcher,
            error.as_mut_ptr(),
            256,
        )
    };
    assert_eq!(status, SOFTCATCH_OK);
    catcher
}

#[test]
fn a_whole_catch_through_the_abi_allocates_nothing() {
    for method in [
        SOFTCATCH_METHOD_FP_IC,
        SOFTCATCH_METHOD_VM_IC,
        SOFTCATCH_METHOD_VM_VIC,
    ] {
        let plant_config = PlantConfig::default();
        let catcher = new_catcher(method, &plant_config);
        let mut plant = Plant::new(plant_config).unwrap();
        let trigger = ObjectObservation::released(plant_config.ball0.position, 0.0).unwrap();
        let mut out: SoftcatchOutput = unsafe { std::mem::zeroed() };
        out.version = SOFTCATCH_ABI_VERSION;
        let (mut allocations, mut ticks, mut caught) = (0, 0, false);
        let mut last = None;
        for _ in 0..2000 {
            let obs = *plant.observation();
            let tick = TickInput {
                robot: obs.robot,
                wrench: obs.wrench,
                wrench_time: obs.robot.time,
                object: (out.phase <= 1)
                    .then(|| trigger.at(obs.robot.time))
                    .flatten(),
            };
            let input = c_input(&tick);
            // SAFETY: valid pointers; this thread owns the catcher.
            let (status, n) =
                count_allocations(|| unsafe { softcatch_step(catcher, &input, &mut out) });
            allocations += n;
            ticks += 1;
            assert_eq!(status, SOFTCATCH_OK, "method {method}, tick {ticks}");
            caught |= out.phase == 2;
            last = Some(input);
            let torque = Vector7::from(out.tau_d);
            if plant.step(Some(&torque)).status != RunStatus::Running {
                break;
            }
        }
        assert!(caught, "method {method}: the catch reached PostCatch");
        // The safe hold and its message allocate nothing either.
        let mut bad = last.unwrap();
        bad.robot.time += 0.001;
        bad.robot.dq[4] = f64::NAN;
        let mut message = [0 as std::ffi::c_char; 256];
        let ((status, text), n) = count_allocations(|| {
            // SAFETY: valid pointers; this thread owns the catcher.
            let s = unsafe { softcatch_step(catcher, &bad, &mut out) };
            // SAFETY: a 256-byte buffer.
            let m = unsafe { softcatch_fault_message(catcher, message.as_mut_ptr(), 256) };
            (s, m)
        });
        allocations += n;
        assert_eq!((status, text), (SOFTCATCH_FAULT, SOFTCATCH_OK));
        assert_eq!(
            allocations, 0,
            "method {method}: {allocations} allocations in {ticks} ticks"
        );
        // SAFETY: from softcatch_catcher_new, not used afterwards.
        unsafe { softcatch_catcher_free(catcher) };
    }
}
