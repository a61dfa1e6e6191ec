"""The simulated AscTec Hummingbird: the full and reduced models, sensors, estimator and
onboard loops stepped at 1 kHz by compiled kernels, alone (`vehicle`) or in batches
(`batch`), and the vehicle served on MAVLink (`server`, `backend`)."""
