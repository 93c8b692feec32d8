# No FEDG: one replay buffer, the task policy acts alone.
enabled: false
