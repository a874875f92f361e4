//! An iceoryx2 service variant that wakes listeners through a POSIX semaphore in shared memory
//! instead of the default Unix datagram socket: everything else is iceoryx2's own `ipc::Service`.
//! Built with the `semaphore-event` feature, it becomes the run's [`super::Ipc`]; all processes
//! of a run must be built alike (a service of one variant is invisible to the other).

use core::fmt::Debug;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    arc_sync_policy, bag, dynamic_storage, event, hash, monitoring, reactor,
    resizable_shared_memory, serialize, shared_memory, static_storage, zero_copy_connection,
};

/// iceoryx2's `ipc::Service` with a semaphore event.
#[derive(Debug, Clone)]
pub struct SemaphoreIpc {}

impl iceoryx2::service::Service for SemaphoreIpc {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    /// The one difference.
    type Event = event::SemaphoreShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<SemaphoreIpc> for SemaphoreIpc {}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::*;

    #[test]
    fn a_semaphore_event_wakes_its_listener_blocking_and_timed() {
        super::super::quiet_logging();
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<SemaphoreIpc>()
            .unwrap();
        let name = ServiceName::new(&format!("swarm/semtest{}/wake", std::process::id())).unwrap();
        let event = node.service_builder(&name).event().create().unwrap();
        let notifier = event.notifier_builder().create().unwrap();
        let listener = event.listener_builder().create().unwrap();
        notifier.notify().unwrap();
        let mut seen = 0;
        listener.blocking_wait(|_| seen += 1).unwrap();
        assert_eq!(seen, 1);
        // Nothing pending: a timed wait returns at its timeout with no event.
        let none = listener
            .timed_wait(|_| seen += 1, std::time::Duration::from_millis(2))
            .unwrap();
        assert_eq!((none, seen), (0, 1));
    }
}
