//! The fixture's per-tick step does not allocate, so a simulated run's timing is the
//! arithmetic's and a controller under test shares the thread without heap noise.

use softcatch_fixtures::scenario::JointHold;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};
use softcatch_tests::alloc::assert_no_alloc;

#[test]
fn plant_step_does_not_allocate() {
    let config = PlantConfig::default();
    let mut plant = Plant::new(config).unwrap();
    let mut hold = JointHold::new(config.q0, config.limits);
    // 400 ticks include the fall, the impact and the contact.
    let in_contact = assert_no_alloc("Plant::step", || {
        let mut in_contact = 0;
        for _ in 0..400 {
            let s = plant.observation().robot;
            let tau = hold.command(&s.q, &s.dq);
            let obs = plant.step(Some(&tau));
            assert_eq!(obs.status, RunStatus::Running);
            in_contact += usize::from(obs.truth.in_contact);
        }
        in_contact
    });
    assert!(in_contact > 10, "{in_contact}");
}
