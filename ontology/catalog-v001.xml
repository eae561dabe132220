<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<catalog prefer="public" xmlns="urn:oasis:names:tc:entity:xmlns:xml:catalog">
    <uri name="http://www.naivphys.org/ont/naivphys-core.owl" uri="naivphys-core.ofn"/>
    <uri name="http://www.naivphys.org/ont/naivphys-kitchen.owl" uri="naivphys-kitchen.ofn"/>
    <uri name="http://www.naivphys.org/ont/naivphys-lab.owl" uri="naivphys-lab.ofn"/>
    <uri name="http://www.naivphys.org/ont/naivphys.owl" uri="naivphys.ofn"/>
</catalog>
