"""Analysis: closed-form optima, energy ledgers, switching functions, independent re-evaluation."""
