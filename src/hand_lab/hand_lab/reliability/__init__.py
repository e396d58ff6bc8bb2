"""What the reliability benchmark measures: node fuzzing, corrupt and content-bad bags, recorder crashes, bag
interoperability and listening sockets (``python -m hand_lab.bench.reliability``)."""
