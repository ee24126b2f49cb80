//! The physics step allocates nothing: a counting global allocator around `step`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use llpm_sim::physics::{step, Data, Model};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_with_contacts_and_limits_does_not_allocate() {
    for m in [Model::hopper(), Model::walker2d()] {
        let mut d = Data::new(&m);
        d.ctrl.fill(0.7);
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let mut rows = 0;
        for _ in 0..2000 {
            step(&m, &mut d);
            rows = rows.max(d.n_constraint_rows());
        }
        let after = ALLOCATIONS.load(Ordering::Relaxed);
        assert!(
            rows > 0,
            "{}: the rollout never touched a constraint",
            m.name
        );
        assert_eq!(after - before, 0, "{}: step allocated", m.name);
    }
}
