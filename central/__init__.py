"""zenswarm's central process: the fleet registry, allocation, and the operator CLI."""
