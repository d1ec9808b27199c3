//! The replay recording: a catch recorded on the fixture reads back to the same inputs, the same
//! model and, replayed, the same outputs bit for bit; a damaged recording is refused by name.

use softcatch_benches::replay::{Setup, encode, model_for, record, replay};
use softcatch_core::catcher::Method;
use softcatch_replay::{FormatError, Recording, TICK_WORDS, tick_from_words, tick_words};

fn setup(method: Method) -> Setup {
    Setup {
        method,
        planner_dt: None,
        work_budget: (method == Method::VmVic).then_some(16),
        prime: method == Method::VmVic,
        wait: false,
        warm_up: true,
    }
}

#[test]
fn a_recorded_catch_replays_to_the_same_outputs_bit_for_bit() {
    let recorded = [record(&setup(Method::FpIc)), record(&setup(Method::VmVic))];
    let bytes = encode(&recorded);
    let recording = Recording::parse(&bytes).expect("parses");
    // The model as the recording rebuilds it is the model file's.
    let (kmp, hvs) = recording.model().expect("builds").expect("present");
    let (file_kmp, file_hvs) = model_for(Method::VmVic).expect("shipped model");
    assert!(
        kmp == file_kmp && hvs == file_hvs,
        "the recording's model differs"
    );
    let catches: Vec<_> = recording.catches().collect();
    assert_eq!(catches.len(), 2);
    for (catch, rec) in catches.iter().zip(&recorded) {
        assert_eq!(catch.config(), rec.config);
        assert_eq!(catch.len(), rec.inputs.len());
        assert!(catch.len() > 1000, "a whole catch: {} ticks", catch.len());
        for (k, input) in rec.inputs.iter().enumerate() {
            assert_eq!(catch.tick(k).unwrap().unwrap(), *input, "tick {k}");
        }
        assert!(catch.tick(catch.len()).is_none());
        let model = (catch.method != Method::FpIc).then(|| (kmp.clone(), hvs.clone()));
        let traces = replay(catch, model).expect("decodes");
        for (k, (t, out)) in traces.iter().zip(&rec.outputs).enumerate() {
            let same = t
                .output
                .torque
                .iter()
                .zip(out.torque.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(
                same && t.output.phase == out.phase,
                "{:?} tick {k}",
                catch.method
            );
        }
    }
    // The primed catch planned in Idle, and the replay says which tick did.
    let primed = replay(catches[1], Some((kmp, hvs))).unwrap();
    let first = primed.iter().position(|t| t.plan.is_some()).unwrap();
    assert!(first < 50, "primed: the first plan at tick {first}");
    assert!(primed[first].describe().starts_with("idle, plan #1 "));
}

#[test]
fn tick_words_round_trip_and_a_bad_object_flag_is_refused() {
    let rec = record(&setup(Method::FpIc));
    for input in rec.inputs.iter().step_by(97) {
        assert_eq!(tick_from_words(&tick_words(input)).unwrap(), *input);
    }
    let mut w = tick_words(&rec.inputs[0]);
    w[TICK_WORDS - 11] = 2.0;
    assert_eq!(
        tick_from_words(&w),
        Err(FormatError::Invalid("tick.object"))
    );
}

#[test]
fn a_damaged_recording_is_refused_by_name() {
    let bytes = encode(&[record(&setup(Method::FpIc))]);
    assert_eq!(
        Recording::parse(b"not one").unwrap_err(),
        FormatError::Magic
    );
    let mut wrong = bytes.clone();
    wrong[0] = b'X';
    assert_eq!(Recording::parse(&wrong).unwrap_err(), FormatError::Magic);
    // Cut inside the ticks, inside the catch's configuration, and with a word too many.
    assert_eq!(
        Recording::parse(&bytes[..bytes.len() - 8]).unwrap_err(),
        FormatError::Truncated("catch.ticks")
    );
    assert_eq!(
        Recording::parse(&bytes[..8 + 16 + 40]).unwrap_err(),
        FormatError::Truncated("catch.config")
    );
    let mut longer = bytes.clone();
    longer.extend(0f64.to_le_bytes());
    assert_eq!(
        Recording::parse(&longer).unwrap_err(),
        FormatError::Invalid("trailing words")
    );
    // Four catches, and a method code that is none.
    let mut many = bytes.clone();
    many[8..16].copy_from_slice(&4f64.to_le_bytes());
    assert_eq!(
        Recording::parse(&many).unwrap_err(),
        FormatError::Invalid("catches")
    );
    let mut method = bytes.clone();
    method[24..32].copy_from_slice(&7f64.to_le_bytes());
    assert_eq!(
        Recording::parse(&method).unwrap_err(),
        FormatError::Invalid("catch.method")
    );
    // A work budget that is not a whole number of units (the catch's tenth configuration
    // word after its method).
    for bad in [2.5, -1.0, f64::NAN] {
        let mut budget = bytes.clone();
        budget[24 + 80..24 + 88].copy_from_slice(&bad.to_le_bytes());
        assert_eq!(
            Recording::parse(&budget).unwrap_err(),
            FormatError::Invalid("catch.work_budget"),
            "{bad}"
        );
    }
    // A model's table the core refuses is named by the core.
    let mut model_bytes = encode(&[record(&setup(Method::VmIc))]);
    let kernel_width = 8 + 16;
    model_bytes[kernel_width..kernel_width + 8].copy_from_slice(&(-1f64).to_le_bytes());
    let r = Recording::parse(&model_bytes).expect("the layout is intact");
    assert!(matches!(r.model(), Err(FormatError::Model(_))));
}
