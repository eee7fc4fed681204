//! The controller's finite state machine (Section 3.1.3, Pseudocode 2).
//!
//! | from           | to            | when                                                    |
//! |----------------|---------------|---------------------------------------------------------|
//! | PASSIVE        | STAND         | a stand request is pending and safety reports OK        |
//! | STAND          | HALT_DAMPING  | safety reports HALT_DAMPING (or goes silent)            |
//! | STAND          | PASSIVE       | the operator asks for PASSIVE                           |
//! | HALT_DAMPING   | STAND         | safety is OK again and a stand request is pending       |
//! | HALT_DAMPING   | PASSIVE       | safety is OK again and nothing is pending               |
//! | STAND          | BALANCE       | balance is wanted and STAND has settled (`balance_ready`)|
//! | BALANCE        | STAND         | the operator asks for STAND                             |
//! | BALANCE        | HALT_DAMPING  | safety reports HALT_DAMPING (or goes silent)            |
//! | BALANCE        | PASSIVE       | the operator asks for PASSIVE                           |
//! | BALANCE        | WALK          | walking is wanted and BALANCE has run long enough (`walk_ready`) |
//! | WALK           | BALANCE       | walking is no longer wanted and WALK has stopped stepping (`walk_stopped`) |
//! | WALK           | HALT_DAMPING  | safety reports HALT_DAMPING (or goes silent)            |
//! | WALK           | PASSIVE       | the operator asks for PASSIVE                           |
//! | WALK           | RUN           | running is wanted (the stepping goes on: RUN is WALK's machine with flight phases) |
//! | RUN            | WALK          | walking, not running, is wanted                         |
//! | RUN            | BALANCE       | stepping is no longer wanted and RUN has stopped stepping (`walk_stopped`) |
//! | RUN            | HALT_DAMPING  | safety reports HALT_DAMPING (or goes silent)            |
//! | RUN            | PASSIVE       | the operator asks for PASSIVE                           |
//!
//! Balance is wanted after an operator BALANCE request (which is also a stand request, so
//! BALANCE is reached through STAND from PASSIVE), and from start-up when `auto_balance` is
//! set; a STAND request clears it. A WALK request wants BALANCE and walking, so WALK is reached
//! through STAND and BALANCE; a BALANCE or STAND request clears walking, and WALK first comes
//! to a stop in double support. A RUN request wants walking and running: RUN is reached through
//! BALANCE and WALK, and hands back to WALK on a WALK request without stopping (the walk–run
//! continuum of Section 4.3.2). A halt clears walking and running: after a re-arm the robot
//! balances and does not walk or run off on its own.
//!
//! A stand request becomes pending on an operator STAND request, on an operator re-arm, and
//! at start-up when `auto_stand` is set; a PASSIVE request clears it. PASSIVE ignores a latched
//! safety (it commands nothing), so a controller restarted after a crash stays PASSIVE until
//! the operator re-arms: the re-arm clears safety's latch and is itself the stand request.

pub use artemis_msgs::{FsmState, ModeRequest};

/// What the FSM sees each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FsmInputs {
    /// Safety reports OK with a fresh status.
    pub safety_ok: bool,
    /// The operator's newest mode request, if one arrived this tick.
    pub request: Option<ModeRequest>,
    /// The operator sent a re-arm this tick.
    pub rearm: bool,
    /// STAND has settled and a state estimate is available: BALANCE may start.
    pub balance_ready: bool,
    /// BALANCE has run long enough: WALK may start.
    pub walk_ready: bool,
    /// WALK has come to a stop with both feet down: BALANCE may take over.
    pub walk_stopped: bool,
}

/// The FSM state and its pending request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fsm {
    state: FsmState,
    stand_pending: bool,
    balance_wanted: bool,
    walk_wanted: bool,
    run_wanted: bool,
}

impl Fsm {
    /// Starts in PASSIVE; `auto_stand` makes a stand request pending.
    pub fn new(auto_stand: bool) -> Self {
        Fsm {
            state: FsmState::Passive,
            stand_pending: auto_stand,
            balance_wanted: false,
            walk_wanted: false,
            run_wanted: false,
        }
    }

    /// Like [`Fsm::new`]; `auto_balance` makes BALANCE wanted from the start.
    pub fn with_balance(auto_stand: bool, auto_balance: bool) -> Self {
        Fsm {
            balance_wanted: auto_balance,
            ..Fsm::new(auto_stand)
        }
    }

    /// Whether BALANCE is wanted once STAND has settled.
    pub fn balance_wanted(&self) -> bool {
        self.balance_wanted
    }

    /// Whether WALK is wanted once BALANCE is ready.
    pub fn walk_wanted(&self) -> bool {
        self.walk_wanted
    }

    /// Whether RUN is wanted once WALK is stepping.
    pub fn run_wanted(&self) -> bool {
        self.run_wanted
    }

    /// Current state.
    pub fn state(&self) -> FsmState {
        self.state
    }

    /// Whether a stand request is waiting for safety.
    pub fn stand_pending(&self) -> bool {
        self.stand_pending
    }

    /// Applies one tick of inputs; returns `Some(new_state)` on a transition.
    pub fn update(&mut self, inp: &FsmInputs) -> Option<FsmState> {
        match inp.request {
            Some(ModeRequest::Stand) => {
                self.stand_pending = true;
                self.balance_wanted = false;
                self.walk_wanted = false;
                self.run_wanted = false;
            }
            Some(ModeRequest::Balance) => {
                self.stand_pending = true;
                self.balance_wanted = true;
                self.walk_wanted = false;
                self.run_wanted = false;
            }
            Some(ModeRequest::Walk) => {
                self.stand_pending = true;
                self.balance_wanted = true;
                self.walk_wanted = true;
                self.run_wanted = false;
            }
            Some(ModeRequest::Run) => {
                self.stand_pending = true;
                self.balance_wanted = true;
                self.walk_wanted = true;
                self.run_wanted = true;
            }
            Some(ModeRequest::Passive) => {
                self.stand_pending = false;
                self.walk_wanted = false;
                self.run_wanted = false;
            }
            _ => {}
        }
        if inp.rearm {
            self.stand_pending = true;
        }
        let next = match self.state {
            FsmState::Passive if inp.safety_ok && self.stand_pending => FsmState::Stand,
            FsmState::HaltDamping if inp.safety_ok => {
                if self.stand_pending {
                    FsmState::Stand
                } else {
                    FsmState::Passive
                }
            }
            FsmState::Passive | FsmState::HaltDamping => self.state,
            _ if !inp.safety_ok => FsmState::HaltDamping,
            _ if inp.request == Some(ModeRequest::Passive) => FsmState::Passive,
            FsmState::Stand if self.balance_wanted && inp.balance_ready => FsmState::Balance,
            FsmState::Balance if self.walk_wanted && inp.walk_ready => FsmState::Walk,
            FsmState::Balance if !self.balance_wanted => FsmState::Stand,
            FsmState::Walk | FsmState::Run if !self.walk_wanted && inp.walk_stopped => {
                FsmState::Balance
            }
            FsmState::Walk if self.walk_wanted && self.run_wanted => FsmState::Run,
            FsmState::Run if self.walk_wanted && !self.run_wanted => FsmState::Walk,
            s => s,
        };
        if next == FsmState::HaltDamping {
            self.walk_wanted = false;
            self.run_wanted = false;
        }
        if next == FsmState::Stand {
            self.stand_pending = false;
        }
        if next != self.state {
            self.state = next;
            Some(next)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: FsmInputs = FsmInputs {
        safety_ok: true,
        request: None,
        rearm: false,
        balance_ready: false,
        walk_ready: false,
        walk_stopped: false,
    };
    const HALT: FsmInputs = FsmInputs {
        safety_ok: false,
        request: None,
        rearm: false,
        balance_ready: false,
        walk_ready: false,
        walk_stopped: false,
    };

    #[test]
    fn balance_is_reached_through_stand_and_left_on_request() {
        let mut f = Fsm::new(false);
        let ready = FsmInputs {
            balance_ready: true,
            ..OK
        };
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Balance),
                ..OK
            }),
            Some(FsmState::Stand)
        );
        assert_eq!(f.update(&OK), None, "waits until STAND has settled");
        assert_eq!(f.update(&ready), Some(FsmState::Balance));
        assert_eq!(f.update(&ready), None);
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Stand),
                ..ready
            }),
            Some(FsmState::Stand)
        );
        assert_eq!(f.update(&ready), None, "STAND request clears balance");
        // Auto balance: from start-up, and again after a halt and re-arm.
        let mut g = Fsm::with_balance(true, true);
        assert_eq!(g.update(&ready), Some(FsmState::Stand));
        assert_eq!(g.update(&ready), Some(FsmState::Balance));
        assert_eq!(g.update(&HALT), Some(FsmState::HaltDamping));
        assert_eq!(
            g.update(&FsmInputs {
                rearm: true,
                ..ready
            }),
            Some(FsmState::Stand)
        );
        assert_eq!(g.update(&ready), Some(FsmState::Balance));
        assert_eq!(
            g.update(&FsmInputs {
                request: Some(ModeRequest::Passive),
                ..ready
            }),
            Some(FsmState::Passive)
        );
    }

    #[test]
    fn walk_is_reached_through_balance_and_stops_back_into_balance() {
        let mut f = Fsm::new(false);
        let walk = FsmInputs {
            request: Some(ModeRequest::Walk),
            ..OK
        };
        assert_eq!(f.update(&walk), Some(FsmState::Stand));
        let settled = FsmInputs {
            balance_ready: true,
            ..OK
        };
        assert_eq!(f.update(&settled), Some(FsmState::Balance));
        assert_eq!(f.update(&settled), None, "BALANCE runs a while first");
        let ready = FsmInputs {
            walk_ready: true,
            ..OK
        };
        assert_eq!(f.update(&ready), Some(FsmState::Walk));
        // A balance request stops walking, but WALK stays until it has stopped stepping.
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Balance),
                ..OK
            }),
            None
        );
        assert_eq!(f.update(&OK), None);
        let stopped = FsmInputs {
            walk_stopped: true,
            ..OK
        };
        assert_eq!(f.update(&stopped), Some(FsmState::Balance));
        assert_eq!(f.update(&ready), None, "walking is no longer wanted");
        // A halt while walking clears walking: after the re-arm, BALANCE, not WALK.
        f.update(&walk);
        assert_eq!(f.update(&ready), Some(FsmState::Walk));
        assert_eq!(f.update(&HALT), Some(FsmState::HaltDamping));
        assert_eq!(
            f.update(&FsmInputs { rearm: true, ..OK }),
            Some(FsmState::Stand)
        );
        assert_eq!(f.update(&settled), Some(FsmState::Balance));
        assert_eq!(f.update(&ready), None);
        // PASSIVE from WALK is immediate.
        f.update(&walk);
        f.update(&ready);
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Passive),
                ..OK
            }),
            Some(FsmState::Passive)
        );
    }

    #[test]
    fn auto_stand_waits_for_safety() {
        let mut f = Fsm::new(true);
        assert_eq!(f.update(&HALT), None);
        assert_eq!(f.state(), FsmState::Passive);
        assert_eq!(f.update(&OK), Some(FsmState::Stand));
    }

    #[test]
    fn trip_while_standing_halts_and_rearm_returns_to_stand() {
        let mut f = Fsm::new(true);
        f.update(&OK);
        assert_eq!(f.update(&HALT), Some(FsmState::HaltDamping));
        // Still latched: stays.
        assert_eq!(
            f.update(&FsmInputs {
                rearm: true,
                ..HALT
            }),
            None
        );
        // Safety cleared by the re-arm: back to STAND.
        assert_eq!(f.update(&OK), Some(FsmState::Stand));
    }

    #[test]
    fn restarted_controller_stays_passive_until_rearm() {
        let mut f = Fsm::new(false);
        for _ in 0..10 {
            assert_eq!(f.update(&HALT), None);
        }
        assert_eq!(
            f.update(&OK),
            None,
            "safety OK alone does not move the robot"
        );
        assert_eq!(f.state(), FsmState::Passive);
        assert_eq!(
            f.update(&FsmInputs { rearm: true, ..OK }),
            Some(FsmState::Stand)
        );
    }

    #[test]
    fn passive_request_wins_over_pending_stand() {
        let mut f = Fsm::new(true);
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Passive),
                ..OK
            }),
            None
        );
        assert_eq!(f.state(), FsmState::Passive);
        f.update(&FsmInputs {
            request: Some(ModeRequest::Stand),
            ..OK
        });
        assert_eq!(f.state(), FsmState::Stand);
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Passive),
                ..OK
            }),
            Some(FsmState::Passive)
        );
        // Halted without a pending request: back to PASSIVE once safety is OK.
        let mut g = Fsm::new(true);
        g.update(&OK);
        g.update(&HALT);
        g.update(&FsmInputs {
            request: Some(ModeRequest::Passive),
            ..HALT
        });
        assert_eq!(g.update(&OK), Some(FsmState::Passive));
    }

    #[test]
    fn run_is_reached_through_walk_and_hands_back_without_stopping() {
        let mut f = Fsm::new(false);
        let run = FsmInputs {
            request: Some(ModeRequest::Run),
            ..OK
        };
        assert_eq!(f.update(&run), Some(FsmState::Stand));
        let settled = FsmInputs {
            balance_ready: true,
            ..OK
        };
        assert_eq!(f.update(&settled), Some(FsmState::Balance));
        let ready = FsmInputs {
            walk_ready: true,
            ..OK
        };
        assert_eq!(f.update(&ready), Some(FsmState::Walk));
        assert_eq!(f.update(&OK), Some(FsmState::Run), "stepping, then running");
        // WALK and RUN hand over both ways while stepping.
        let walk = FsmInputs {
            request: Some(ModeRequest::Walk),
            ..OK
        };
        assert_eq!(f.update(&walk), Some(FsmState::Walk));
        assert_eq!(f.update(&run), Some(FsmState::Run));
        // A balance request stops stepping; RUN stays until stopped, then BALANCE.
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Balance),
                ..OK
            }),
            None
        );
        assert_eq!(f.state(), FsmState::Run);
        let stopped = FsmInputs {
            walk_stopped: true,
            ..OK
        };
        assert_eq!(f.update(&stopped), Some(FsmState::Balance));
        assert_eq!(f.update(&ready), None);
        // A halt clears running: after the re-arm, BALANCE.
        f.update(&run);
        f.update(&ready);
        assert_eq!(f.update(&OK), Some(FsmState::Run));
        assert_eq!(f.update(&HALT), Some(FsmState::HaltDamping));
        assert_eq!(
            f.update(&FsmInputs { rearm: true, ..OK }),
            Some(FsmState::Stand)
        );
        assert_eq!(f.update(&settled), Some(FsmState::Balance));
        assert_eq!(f.update(&ready), None);
        assert!(!f.run_wanted());
        // PASSIVE from RUN is immediate.
        f.update(&run);
        f.update(&ready);
        f.update(&OK);
        assert_eq!(f.state(), FsmState::Run);
        assert_eq!(
            f.update(&FsmInputs {
                request: Some(ModeRequest::Passive),
                ..OK
            }),
            Some(FsmState::Passive)
        );
    }
}
