"""The monitor page: what the paper's participant sees, served on localhost (`server.MonitorServer`)."""
