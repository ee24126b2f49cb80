//! llpm-nn: small, fast multilayer perceptrons on faer, in f32.
//! Forward, backward, Adam, initialisation, running normaliser, policy heads, safetensors I/O.
//! A leaf: knows no reinforcement learning.
