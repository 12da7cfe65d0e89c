"""The registered plants: the chapter's Euler-angle model and the rigid-body quadrotor."""
