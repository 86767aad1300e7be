"""The paper's metrics, each a small function: active tracking (AD-VAT) and event boundaries (GEBD)."""
