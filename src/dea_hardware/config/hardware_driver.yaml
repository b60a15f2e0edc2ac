# hardware_driver's parameters for the paper's rig: `ros2 run dea_hardware hardware_driver
# --ros-args --params-file hardware_driver.yaml`. Every value here is the node's default; edit
# what differs on your rig (the package README says what each one does).
hardware_driver:
  ros__parameters:
    backend: udp            # udp or serial
    sample_rate: 1000.0     # Hz, the device's
    udp:
      local_address: 127.0.0.1    # 0.0.0.0 to listen on every interface
      local_port: 50001
      device_address: 127.0.0.1   # the real-time I/O target (dSPACE, Speedgoat, MCU)
      device_port: 50002
    serial:
      port: /dev/ttyACM0
      baudrate: 921600
    scaling:                # 16-bit DAC 0-10 V -> Trek 10/10B-HS x1000; LK-H085 2 mm/V -> 16-bit ADC
      amplifier_gain: 1000.0
      dac_bits: 16
      dac_min_volts: 0.0
      dac_max_volts: 10.0
      adc_bits: 16
      adc_min_volts: -10.0
      adc_max_volts: 10.0
      sensor_metres_per_volt: 0.002
      sensor_offset: 0.0
    safety:
      max_voltage: 4000.0           # V; the paper stays below 4 kV
      absolute_max_voltage: 4500.0  # V; breakdown is near 4.5 kV
      slew_rate: 1000000.0          # V/s; PBSMC chatters under 1e5 (package README)
      command_timeout: 0.05         # s
      sample_timeout: 0.05          # s
      command_max_age: 0.005        # s; only answers to samples this recent act (5 samples)
      sensor_min: -0.02             # m
      sensor_max: 0.02              # m
