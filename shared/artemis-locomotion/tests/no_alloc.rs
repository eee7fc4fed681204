//! Allocation in steady planner steps (hot loops do not allocate): the command filter, the gait
//! scheduler and both footstep planners allocate nothing; a swing re-solve allocates only
//! clarabel 0.11's one timer map per `solve` (two solves per update; see
//! `shared/artemis-wbc/tests/no_alloc.rs` for why). One test per binary, so the counting
//! allocator sees only this work.

use artemis_locomotion::commands::{CommandConfig, CommandFilter, RawCommand};
use artemis_locomotion::footstep::{FootstepConfig, FootstepInput, FootstepPlanner, PlannerKind};
use artemis_locomotion::gait::{GaitConfig, GaitScheduler};
use artemis_locomotion::swing::{SwingConfig, SwingTrajectory};

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

#[test]
fn steady_planner_steps_do_not_allocate() {
    let mut filter = CommandFilter::new(CommandConfig::default());
    let mut gait = GaitScheduler::new(GaitConfig::default());
    let planners = [PlannerKind::Alip, PlannerKind::Raibert].map(|planner| {
        FootstepPlanner::new(FootstepConfig {
            planner,
            ..FootstepConfig::default()
        })
    });
    let mut swing = SwingTrajectory::new(SwingConfig::default());
    swing.start(0.0, 0.45, [0.0, 0.1, 0.0], 0.0);
    swing.update(0.0, [0.2, 0.1, 0.0], 0.0).unwrap();
    gait.start(0.0, 0);
    let inp = FootstepInput {
        swing_foot: 0,
        stance: [0.0, -0.1, 0.0],
        com: [0.0, 0.0, 0.8],
        com_vel: [0.1, 0.05, 0.0],
        angular_momentum: [0.1, 0.2, 0.0],
        mass: 37.0,
        height: 0.8,
        time_to_touchdown: 0.3,
        flight_before_touchdown: 0.0,
        next_flight_time: 0.0,
        next_step_time: 0.45,
        stance_time: 0.45,
        heading: 0.2,
        velocity: [0.3, 0.0],
    };
    let ((), n) = artemis_alloc_count::count(|| {
        for k in 0..2000 {
            let t = k as f64 * 0.002;
            let raw = RawCommand {
                velocity: [0.3, 0.0, 0.1],
                rpy: [0.0; 3],
                age: 0.0,
            };
            filter.step(&raw, 0.002);
            gait.update(t, [k % 200 > 100, k % 200 < 100]);
            for p in &planners {
                std::hint::black_box(p.plan(&inp));
                std::hint::black_box(p.plan_capture(&inp, 0.03));
            }
        }
    });
    assert_eq!(n, 0, "allocations in filter, gait and footstep planners");
    let before = artemis_alloc_count::allocations();
    for k in 1..100 {
        swing
            .update(k as f64 * 0.002, [0.2 + 0.001 * k as f64, 0.1, 0.0], 0.0)
            .unwrap();
    }
    let n = artemis_alloc_count::allocations() - before;
    assert!(
        n <= 2 * 99,
        "{n} allocations in 99 swing re-solves (clarabel's timers: 198)"
    );
}
