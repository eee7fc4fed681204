use super::*;

fn settings(text: &str) -> Result<RtSettings, String> {
    #[derive(Deserialize)]
    struct W {
        realtime: RtSettings,
    }
    let w: W = toml::from_str(text).map_err(|e| e.to_string())?;
    w.realtime.validate()?;
    Ok(w.realtime)
}

#[test]
fn profile_settings_parse_and_become_the_shared_options() {
    let s = settings(
        "realtime = { priority = 75, threads = { planner = 70 }, lock_memory = true, cpus = [1, 0] }",
    )
    .unwrap();
    assert_eq!(s.priority, Some(75));
    assert_eq!(s.threads.get("planner"), Some(&70));
    assert!(!s.is_empty());
    assert_eq!(
        s.to_args(),
        [
            "--rt-priority",
            "75",
            "--rt-thread",
            "planner=70",
            "--rt-lock-memory",
            "--rt-cpus",
            "1,0"
        ]
    );
    assert!(s.check_threads(&["planner"]).is_ok());
    let e = s.check_threads(&["upper"]).unwrap_err();
    assert!(e.contains("planner") && e.contains("upper"), "{e}");
    let e = s.check_threads(&[]).unwrap_err();
    assert!(e.contains("--rt-priority"), "{e}");
    let none = settings("realtime = {}").unwrap();
    assert!(none.is_empty() && none.to_args().is_empty());
}

#[test]
fn bad_settings_name_the_field_and_the_value() {
    for (text, needle) in [
        ("realtime = { priority = 0 }", "priority = 0"),
        ("realtime = { priority = 100 }", "priority = 100"),
        (
            "realtime = { threads = { planner = -1 } }",
            "threads.planner = -1",
        ),
        ("realtime = { threads = { \"a b\" = 5 } }", "\"a b\""),
        ("realtime = { cpus = [1, 1] }", "CPU 1 is listed twice"),
        ("realtime = { cpus = [-1] }", "cpus: -1"),
        ("realtime = { cpus = [5000] }", "cpus: 5000"),
        ("realtime = { priority = \"high\" }", "priority"),
        ("realtime = { prio = 5 }", "prio"),
    ] {
        let e = settings(text).unwrap_err();
        assert!(e.contains(needle), "{text}: {e}");
    }
}

#[test]
fn cpu_lists_and_thread_options_parse_like_taskset() {
    assert_eq!(parse_cpus("0,2-3").unwrap(), [0, 2, 3]);
    assert_eq!(parse_cpus("1").unwrap(), [1]);
    for bad in ["", "a", "3-1", "0,0", "-1", "99999"] {
        assert!(parse_cpus(bad).is_err(), "{bad:?}");
    }
    assert_eq!(parse_thread("planner=70").unwrap(), ("planner".into(), 70));
    for bad in ["planner", "planner=0", "planner=x", "=5"] {
        assert!(parse_thread(bad).is_err(), "{bad:?}");
    }
    assert_eq!(cpu_list(&[5, 1, 2, 3]), "1-3,5");
}

#[test]
fn nothing_asked_is_nothing_said() {
    let mut rt = Realtime::start(&RtSettings::default());
    rt.main_thread("main");
    let h = std::thread::spawn(|| ());
    rt.thread("planner", &h);
    h.join().unwrap();
    assert_eq!(rt.summary(), None);
    assert_eq!(rt.warning(), None);
}

#[test]
fn the_current_cpus_are_applied_and_reported() {
    // The mask this process already has: applying it changes nothing for other tests.
    let set = nix::sched::sched_getaffinity(Pid::from_raw(0)).unwrap();
    let cpus: Vec<i64> = (0..MAX_CPUS)
        .filter(|c| set.is_set(*c).unwrap())
        .map(|c| c as i64)
        .collect();
    let rt = Realtime::start(&RtSettings {
        cpus: cpus.clone(),
        ..Default::default()
    });
    assert_eq!(rt.warning(), None);
    assert_eq!(rt.summary(), Some(format!("CPUs {}", cpu_list(&cpus))));
}

#[test]
fn a_thread_that_ended_before_its_mask_was_set_is_no_refusal() {
    // The race a process with short-lived threads (or a test binary) has between listing its
    // threads and setting each one's mask.
    let set = nix::sched::sched_getaffinity(Pid::from_raw(0)).unwrap();
    let ended = std::thread::spawn(nix::unistd::gettid)
        .join()
        .unwrap()
        .as_raw();
    assert_eq!(
        nix::sched::sched_setaffinity(Pid::from_raw(ended), &set),
        Err(nix::errno::Errno::ESRCH)
    );
    assert_eq!(set_affinity(&[0, ended], &set), Ok(()));
    let mut none = CpuSet::new();
    none.set(MAX_CPUS - 1).unwrap();
    assert!(set_affinity(&[ended, 0], &none).is_err());
}

#[test]
fn refusals_make_exactly_one_warning_naming_each_and_how_to_grant_it() {
    // Real refusals that need no privileges to provoke: the kernel rejects a FIFO priority
    // above 99 and a CPU this machine lacks (nothing is changed by either). Validation would
    // refuse both earlier; here they stand in for a missing capability.
    let mut rt = Realtime::start(&RtSettings {
        priority: Some(100),
        cpus: vec![MAX_CPUS as i64 - 1],
        threads: [("planner".to_owned(), 100)].into(),
        ..Default::default()
    });
    rt.main_thread("interface");
    // A live thread, as the controller's planner is when it is prioritised.
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let h = std::thread::spawn(move || rx.recv());
    rt.thread("planner", &h);
    drop(tx);
    let _ = h.join();
    assert_eq!(rt.summary(), None);
    let w = rt.warning().unwrap();
    assert!(!w.contains('\n'), "{w}");
    assert_eq!(w.matches("warning").count(), 1, "{w}");
    for needle in [
        "SCHED_FIFO 100 (interface), SCHED_FIFO 100 (planner)",
        "CAP_SYS_NICE",
        "ulimit -r",
        &format!("CPU affinity {}", MAX_CPUS - 1),
        "nproc",
    ] {
        assert!(w.contains(needle), "{needle:?} missing: {w}");
    }
    // The calling thread kept the normal scheduler.
    let me = observe(std::process::id()).unwrap();
    assert!(me.threads.iter().all(|t| t.policy == 0), "{me:?}");
}

#[test]
fn proc_files_are_read_back() {
    let line = "1234 (artemis-contr oller) S 1 2 3 0 -1 4194560 100 0 0 0 5 6 0 0 -51 0 3 0 \
                99 100000 200 18446744073709551615 1 1 0 0 0 0 0 0 0 0 0 0 17 1 70 1 0 0 0";
    let t = parse_stat(line).unwrap();
    assert_eq!(t.name, "artemis-contr oller");
    assert_eq!((t.rt_priority, t.policy), (70, 1));
    let (kib, cpus) = parse_status("Name:\tx\nVmLck:\t  204800 kB\nCpus_allowed_list:\t1\n");
    assert_eq!((kib, cpus.as_str()), (204800, "1"));
    let o = Observed {
        threads: vec![
            t,
            ThreadSched {
                name: "main".into(),
                policy: 0,
                rt_priority: 0,
            },
        ],
        locked_kib: kib,
        cpus,
    };
    assert_eq!(
        o.summary(),
        "FIFO 70 artemis-contr oller (+1 normal); locked 200 MiB; CPUs 1"
    );
    // This process, as the kernel shows it.
    let me = observe(std::process::id()).unwrap();
    assert!(!me.threads.is_empty() && !me.cpus.is_empty(), "{me:?}");
    assert!(
        me.summary().starts_with("normal scheduling; "),
        "{}",
        me.summary()
    );
}
