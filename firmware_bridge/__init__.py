"""The layer every process shares: links, device protocols and the Zenoh bus contract."""
