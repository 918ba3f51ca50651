"""Running the stack: keys and certificates, the Zenoh router, the demo, an in-process scripted session."""
