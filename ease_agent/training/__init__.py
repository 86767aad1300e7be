"""Learning the policy in the twin (`ease train`)."""
