//! Whether physics is still making progress: the supervisor kills a physics that has done
//! nothing for [`PHYSICS_SILENT`](super::supervise::PHYSICS_SILENT). A tick is progress, and so is
//! any other step of its work that its liveness file counts (a frame recorded, a stage of
//! finishing): at the end of a large run physics's tick stands still for seconds while its
//! recorder drains.

/// What the liveness file says physics has done: its last tick and its other work.
pub(crate) type Progress = (u64, u64);

/// Before the liveness file is first read.
const NONE_YET: Progress = (u64::MAX, u64::MAX);

#[derive(Debug, Default)]
pub(crate) struct PhysicsProgress {
    /// The progress last seen, and when it was first seen (ns).
    last: Option<(Progress, u64)>,
}

impl PhysicsProgress {
    /// Takes what the liveness file says at `now` (`None` while there is no file; physics has
    /// been running since `since`) and returns since when physics has made no progress (ns).
    /// With no file after the first look there is nothing to judge physics by: it is never
    /// found stuck for that.
    pub(crate) fn observe(&mut self, seen: Option<Progress>, since: u64, now: u64) -> u64 {
        match (self.last, seen) {
            (Some((last, _)), Some(p)) if p == last => {}
            (None, None) => self.last = Some((NONE_YET, since)),
            (_, p) => self.last = Some((p.unwrap_or(NONE_YET), now)),
        }
        self.last.map_or(now, |(_, at)| at)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_or_other_work_is_progress_and_nothing_is_not() {
        let mut p = PhysicsProgress::default();
        assert_eq!(
            p.observe(None, 10, 50),
            10,
            "no file yet: silent since it started"
        );
        // A physics whose liveness thread could not start is said so and not judged.
        assert_eq!(
            p.observe(None, 10, 90),
            90,
            "still no file: nothing to judge by"
        );
        assert_eq!(
            p.observe(Some((0, 0)), 10, 100),
            100,
            "the first file is progress"
        );
        assert_eq!(p.observe(Some((5, 0)), 10, 200), 200, "a tick");
        assert_eq!(p.observe(Some((5, 0)), 10, 300), 200, "nothing since 200");
        assert_eq!(
            p.observe(Some((5, 1)), 10, 400),
            400,
            "a frame recorded, tick unchanged"
        );
        assert_eq!(p.observe(Some((5, 1)), 10, 9_000), 400);
        assert_eq!(p.observe(None, 10, 9_100), 9_100, "the file went: a change");
    }
}
