//! Fitted-Q / approximate policy iteration with a reservoir critic (issue 4).
