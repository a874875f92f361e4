//! The wire messages as iceoryx2 zero-copy payloads. The domain types (`swarm_model::messages`)
//! know nothing of iceoryx2; these transparent wrappers add the one promise iceoryx2 needs of a
//! payload, and dereference to the message so that physics senses and agents answer straight into
//! shared memory.

use iceoryx2::prelude::ZeroCopySend;
use std::ops::{Deref, DerefMut};
use swarm_model::messages::{Command, Measurement};

macro_rules! payload {
    ($(#[$doc:meta])* $name:ident($message:ty)) => {
        $(#[$doc])*
        #[repr(transparent)]
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct $name(pub $message);

        // SAFETY: the message is `#[repr(C)]` plain data of fixed size: numbers, fixed arrays of
        // numbers and fieldless `repr(u8)` enums, with no pointer, reference or heap handle, so it
        // is self-contained and means the same in every process of the run. The wrapper is
        // `repr(transparent)`, so its layout is the message's. iceoryx2 checks the type's name,
        // size and alignment when a port connects; only processes of the same build connect, and
        // they write the enums only from valid values.
        unsafe impl ZeroCopySend for $name {}

        impl Deref for $name {
            type Target = $message;
            fn deref(&self) -> &$message {
                &self.0
            }
        }

        impl std::borrow::Borrow<$message> for $name {
            fn borrow(&self) -> &$message {
                &self.0
            }
        }

        impl DerefMut for $name {
            fn deref_mut(&mut self) -> &mut $message {
                &mut self.0
            }
        }
    };
}

payload!(
    /// A [`Measurement`] in shared memory (physics -> agent).
    MeasurementPayload(Measurement)
);
payload!(
    /// A [`Command`] in shared memory (agent -> physics).
    CommandPayload(Command)
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payloads_have_the_layout_of_their_messages() {
        assert_eq!(size_of::<MeasurementPayload>(), size_of::<Measurement>());
        assert_eq!(align_of::<MeasurementPayload>(), align_of::<Measurement>());
        assert_eq!(size_of::<CommandPayload>(), size_of::<Command>());
        assert_eq!(align_of::<CommandPayload>(), align_of::<Command>());
    }
}
