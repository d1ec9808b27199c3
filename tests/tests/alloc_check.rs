//! The zero-allocation check itself: it must catch an allocation and pass a core call that
//! does not allocate.

use heapless::Vec as FixedVec;
use nalgebra::Vector3;
use softcatch_core::predict::{Ballistic, ObjectState};
use softcatch_tests::alloc::{assert_no_alloc, count_allocations};

#[test]
fn catches_a_heap_allocation() {
    let (v, n) = count_allocations(|| vec![1.0_f64; 16]);
    assert_eq!(v.len(), 16);
    assert!(n >= 1, "a Vec allocation went unnoticed");
    let (_, n) = count_allocations(|| {
        let mut v: Vec<u8> = Vec::with_capacity(1);
        v.extend_from_slice(&[0; 64]); // forces a realloc
        v
    });
    assert!(n >= 2, "alloc + realloc should count twice, counted {n}");
}

#[test]
#[should_panic(expected = "allocated")]
fn assert_no_alloc_fails_on_allocation() {
    assert_no_alloc("boxing", || Box::new(3_u64));
}

#[test]
fn passes_a_non_allocating_core_call() {
    let b = Ballistic::free_fall(Vector3::new(0.0, 0.0, 0.77)).unwrap();
    let mut buf: Box<FixedVec<ObjectState, 512>> = Box::default();
    let end = assert_no_alloc("Ballistic::sample_until_height", || {
        b.sample_until_height(0.0, 1e-3, 0.0, &mut buf).unwrap()
    });
    assert_eq!(end.steps(), 398);
}
