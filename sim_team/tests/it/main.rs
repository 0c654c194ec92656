//! Integration tests of the simulator driving the room awareness.

mod head_only;
