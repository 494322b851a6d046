"""Paper 003: one vehicle with a 4-joint arm; the centre of gravity from the joints and the
grasped mass from the thrust, compensated in the position loop and the autopilot's attitude
loop."""
