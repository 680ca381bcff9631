# defaults of test_settings.DemoSettings
timeout_s: 0.5     # [s]
retries: 3
enabled: true
mode: safe
gains: [1.0, 2.0, 3.0]
horizon: null
