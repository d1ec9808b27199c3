//! The C ABI from C: a whole catch of each method, and of VM-VIC with the 4 ms planner the
//! configuration selects, run in closed loop on the fixture in Rust (the core's own API, on
//! the inputs as the ABI converts them), recorded, then replayed by
//! `tests/catch.c` through `include/softcatch.h` and `libsoftcatch.a`, compiled here with the
//! system C compiler (`$CC`, default `cc`). The C program must reproduce every output bit for
//! bit (the same code on the same inputs) and give each bad input its status.
#![allow(unsafe_code)] // the recording is the structs' bytes, as C reads them

use std::path::{Path, PathBuf};
use std::process::Command;

use softcatch::{
    SOFTCATCH_ABI_VERSION, SOFTCATCH_FAULT, SOFTCATCH_METHOD_FP_IC, SOFTCATCH_METHOD_VM_IC,
    SOFTCATCH_METHOD_VM_VIC, SOFTCATCH_OK, SOFTCATCH_ROBOT_PANDA, SoftcatchConfig, SoftcatchInput,
    SoftcatchOutput, c_input, c_output, core_config, core_input, softcatch_config_default,
};
use softcatch_core::catcher::{
    Catcher, ObjectObservation, PLANNER_WORK_BUDGET_4MS, Phase, Status, TickInput, TickOutput,
};
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};

const MAGIC: u32 = 0x5343_4331;
const TICKS: usize = 2000;

fn crate_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn model_path() -> PathBuf {
    crate_dir().join("../../fixtures/models/post_catch.json")
}

fn bytes_of<T>(v: &T) -> &[u8] {
    // SAFETY: a repr(C) struct of numbers, read as its bytes for a file C reads back.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }
}

/// The configuration of a catch on the default fixture, as a C caller would write it.
fn config(method: u32, plant: &PlantConfig) -> SoftcatchConfig {
    let mut c = std::mem::MaybeUninit::<SoftcatchConfig>::uninit();
    // SAFETY: a writable struct.
    assert_eq!(
        unsafe { softcatch_config_default(SOFTCATCH_ROBOT_PANDA, c.as_mut_ptr()) },
        SOFTCATCH_OK
    );
    // SAFETY: initialised by the call above.
    let mut c = unsafe { c.assume_init() };
    let plate = plant.tool.contact_config();
    c.method = method;
    c.object_mass = plant.ball.mass;
    c.object_radius = plant.ball.radius;
    c.object_restitution = plant.contact.restitution;
    c.has_contact_law = 1;
    c.contact_stiffness = plant.contact.stiffness;
    c.contact_exponent = plant.contact.exponent;
    c.plate_mass = plate.plate_mass;
    c.plate_com = plate.plate_com.into();
    c.sensor_offset = plant.tool.sensor_in_ee().into();
    c
}

/// Runs the catch of `c` in Rust and writes the recording; returns the phases it went through
/// and the plans it made.
fn record(c: SoftcatchConfig, path: &Path) -> (Vec<Phase>, u32) {
    let plant_config = PlantConfig::default();
    let method = c.method;
    let model = (method != SOFTCATCH_METHOD_FP_IC).then(|| {
        let text = std::fs::read_to_string(model_path()).expect("the shipped model");
        let m = <softcatch_model::ModelFile>::from_json(&text)
            .and_then(|f| f.build())
            .expect("the shipped model builds");
        (*m.kmp, *m.stiffness)
    });
    let mut catcher = Box::new(Catcher::new(core_config(&c).unwrap(), model).unwrap());
    let mut plant = Plant::new(plant_config).unwrap();
    let trigger = ObjectObservation::released(plant_config.ball0.position, 0.0).unwrap();
    let mut file = Vec::new();
    file.extend(
        [MAGIC, SOFTCATCH_ABI_VERSION, 0, 0]
            .iter()
            .flat_map(|w| w.to_ne_bytes()),
    );
    file.extend_from_slice(bytes_of(&c));
    let mut phases = Vec::new();
    let mut out = TickOutput::default();
    let mut ticks = 0u32;
    for _ in 0..TICKS {
        let obs = *plant.observation();
        let in_flight = matches!(catcher.phase(), Phase::Idle | Phase::PreCatch);
        let tick = TickInput {
            robot: obs.robot,
            wrench: obs.wrench,
            wrench_time: obs.robot.time,
            object: if in_flight {
                trigger.at(obs.robot.time)
            } else {
                None
            },
        };
        let input: SoftcatchInput = c_input(&tick);
        let status = catcher.step(&core_input(&input), &mut out);
        let expected: SoftcatchOutput = c_output(&out, SOFTCATCH_ABI_VERSION);
        let code: i32 = match status {
            Status::Nominal => SOFTCATCH_OK,
            Status::Fault(_) => SOFTCATCH_FAULT,
        };
        file.extend_from_slice(bytes_of(&input));
        file.extend_from_slice(bytes_of(&expected));
        file.extend_from_slice(&code.to_ne_bytes());
        ticks += 1;
        if phases.last() != Some(&out.phase) {
            phases.push(out.phase);
        }
        if plant.step(Some(&out.torque)).status != RunStatus::Running {
            break;
        }
    }
    file[8..12].copy_from_slice(&ticks.to_ne_bytes());
    std::fs::write(path, file).expect("write the recording");
    (phases, catcher.plans())
}

/// `libsoftcatch.a` beside this test's binary: cargo builds every crate type of the library
/// into `deps/` for its tests.
fn static_library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let lib = exe.with_file_name("libsoftcatch.a");
    assert!(lib.exists(), "{} was not built", lib.display());
    lib
}

#[test]
fn c_replays_every_method_bit_for_bit_and_names_each_bad_input() {
    let dir = std::env::temp_dir().join(format!("softcatch-capi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join("catch_test");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let built = Command::new(&cc)
        .args([
            "-std=c11",
            "-O1",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
        ])
        .arg("-I")
        .arg(crate_dir().join("include"))
        .arg(crate_dir().join("tests/catch.c"))
        .arg(static_library())
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("the C compiler `{cc}` does not run: {e}"));
    assert!(
        built.status.success(),
        "{cc} failed:\n{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let plant = PlantConfig::default();
    let mut slow = config(SOFTCATCH_METHOD_VM_VIC, &plant);
    slow.planner_dt = 0.004;
    slow.planner_work_budget = PLANNER_WORK_BUDGET_4MS;
    let mut plans = Vec::new();
    for (c, name) in [
        (config(SOFTCATCH_METHOD_FP_IC, &plant), "FP-IC"),
        (config(SOFTCATCH_METHOD_VM_IC, &plant), "VM-IC"),
        (config(SOFTCATCH_METHOD_VM_VIC, &plant), "VM-VIC"),
        (slow, "VM-VIC, 4 ms planner"),
    ] {
        let recording = dir.join(format!("{}.bin", name.replace([' ', ','], "")));
        let (phases, n) = record(c, &recording);
        plans.push(n);
        assert!(
            phases.contains(&Phase::PostCatch) && !phases.contains(&Phase::Fault),
            "{name}: the Rust run caught: {phases:?}"
        );
        let run = Command::new(&exe)
            .arg(model_path())
            .arg(&recording)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&run.stdout);
        println!("{name}:\n{stdout}");
        assert!(
            run.status.success(),
            "{name}: the C replay failed:\n{stdout}\n{}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert!(stdout.contains(" 0 mismatches"), "{stdout}");
    }
    // The planner step set in the configuration reaches the core: the 4 ms planner plans a
    // quarter as often over the same flight (the 1 ms one every tick).
    let (every_tick, every_fourth) = (plans[2], plans[3]);
    println!("VM-VIC plans: {every_tick} at 1 ms, {every_fourth} at 4 ms");
    assert!(
        every_tick > 100 && every_fourth.abs_diff(every_tick.div_ceil(4)) <= 1,
        "plans at 1 ms {every_tick}, at 4 ms {every_fourth}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
