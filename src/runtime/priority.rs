//! Real-time scheduling for the data-path threads that block between work items: the control
//! thread (sleeps until its deadline) and the mocap thread (blocks on the socket). They ask for
//! SCHED_FIFO so a competing CPU load cannot delay a tick; when the OS refuses (not root, no
//! CAP_SYS_NICE or rtprio limit), they stay at normal priority and say so once. Radio threads ask
//! too, below them; their loop sleeps when idle and takes a short break after 2 ms of continuous
//! work (`run_radio_thread`), so a FIFO radio thread can never starve the machine (the operator's
//! kill key must always run). Also the control tick's two helper threads for very large swarms
//! ([`tick_pool`], at the control thread's priority). The only module that touches
//! `thread-priority`.

use thread_priority::{
    set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy, ThreadPriority,
    ThreadPriorityValue, ThreadSchedulePolicy,
};

/// Which thread asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RtThread {
    /// The 200 Hz control thread (highest).
    Control,
    /// The mocap receive thread (just below control).
    Mocap,
    /// A radio thread (below mocap).
    Radio,
}

/// The control tick's two helper threads for a swarm of at least
/// [`PARALLEL_MIN_UAVS`](flockd_core::control::tick::PARALLEL_MIN_UAVS) UAVs (`flockd-tick-0/1`,
/// at the control thread's priority: they carry its tick while it waits). `None` (one pass,
/// said once) if the OS refuses the threads. Each tick hands rayon one job; its injector queue
/// (`crossbeam-deque`) allocates a block per 63 jobs, so from 2,048 UAVs the control thread
/// allocates once every 63 ticks (≈ 3 per second at 200 Hz), and nothing else per tick.
pub fn tick_pool() -> Option<std::sync::Arc<dyn flockd_core::control::tick::Fork>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .thread_name(|i| format!("flockd-tick-{i}"))
        .start_handler(|_| {
            raise_current(RtThread::Control);
        })
        .build();
    match pool {
        Ok(p) => Some(std::sync::Arc::new(p)),
        Err(e) => {
            tracing::warn!(error = %e, "no threads for the control tick: it runs in one pass");
            None
        }
    }
}

/// Switch the calling thread to SCHED_FIFO; returns whether it took effect. A refusal is logged
/// once per thread at `warn` with what to change.
pub fn raise_current(which: RtThread) -> bool {
    let level: u8 = match which {
        RtThread::Control => 60,
        RtThread::Mocap => 55,
        RtThread::Radio => 50,
    };
    let Ok(value) = ThreadPriorityValue::try_from(level) else {
        return false;
    };
    match set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    ) {
        Ok(()) => {
            tracing::info!(thread = ?which, priority = level, "real-time scheduling (SCHED_FIFO)");
            true
        }
        Err(e) => {
            tracing::warn!(
                thread = ?which,
                error = ?e,
                "normal scheduling: SCHED_FIFO refused (run as root or grant CAP_SYS_NICE / an \
                 rtprio limit); ticks may be late under CPU load"
            );
            false
        }
    }
}
