"""Transfer-system compensation between the numerical demand and the actuator command."""
