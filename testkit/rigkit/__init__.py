"""The rig test kit: what the tests and the benchmarks of the rig share, outside the product.

Starting the device emulator (:mod:`rigkit.emulator`), watching and injecting into the link
between the driver and the device (:mod:`rigkit.wire_tap`, :mod:`rigkit.kernel_tap`), hostile
frames and junk (:mod:`rigkit.fuzz`, :mod:`rigkit.junk_flood`), and the reliability experiments
the system test asserts and the benchmark measures (:mod:`rigkit.reliability`).

colcon installs only what is under ``src/``, so nothing here ships with the product, and the
product may not import it (``test/test_layout.py``). ``env.sh`` puts ``testkit/`` on
``PYTHONPATH``: the tests, ``python bench/x.py`` and the processes they start import it by name.
"""
