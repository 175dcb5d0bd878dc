<!-- Participating media: the camera inside a room filled with thin fog (the sensor's
     medium and the room's interior), a glass sphere filled with a scattering medium
     (dielectric boundary, interior juice, exterior fog), a smoke grid in an
     index-matched cube (null boundary, heterogeneous interior read from smoke.vol,
     exterior fog) and a diffuse box, lit by a ceiling light. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="96"/>
    <default name="resy" value="72"/>
    <integrator type="volpath">
        <integer name="max_depth" value="12"/>
    </integrator>
    <medium type="homogeneous" id="fog">
        <rgb name="sigma_t" value="0.08, 0.1, 0.12"/>
        <rgb name="albedo" value="0.9"/>
        <phase type="hg"><float name="g" value="0.5"/></phase>
    </medium>
    <medium type="homogeneous" id="juice">
        <rgb name="sigma_t" value="0.4, 0.6, 1"/>
        <float name="scale" value="5"/>
        <rgb name="albedo" value="0.95, 0.7, 0.4"/>
        <phase type="rayleigh"/>
    </medium>
    <medium type="heterogeneous" id="smoke">
        <volume type="gridvolume" name="sigma_t">
            <string name="filename" value="smoke.vol"/>
            <transform name="to_world"><translate x="-0.5" y="-0.5" z="-0.5"/><scale value="1.4"/><translate x="1.1" y="0.75" z="0"/></transform>
        </volume>
        <float name="scale" value="6"/>
        <rgb name="albedo" value="0.8"/>
        <phase type="isotropic"/>
    </medium>
    <sensor type="perspective">
        <float name="fov" value="55"/>
        <ref id="fog"/>
        <transform name="to_world"><lookat origin="0, 1.4, 3.6" target="0, 0.8, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="cube">
        <transform name="to_world"><scale x="2.5" y="1.6" z="4.2"/><translate y="1.6"/></transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf></bsdf>
        <ref name="interior" id="fog"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.7" y="0.5"/><rotate x="1" angle="90"/><translate y="3.18" z="-0.3"/></transform>
        <emitter type="area"><rgb name="radiance" value="14, 12, 10"/></emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="-0.9" y="0.6" z="-0.2"/>
        <float name="radius" value="0.6"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.33"/></bsdf>
        <ref name="interior" id="juice"/>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.7"/><translate x="1.1" y="0.75" z="0"/></transform>
        <bsdf type="null"/>
        <ref name="interior" id="smoke"/>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.3"/><rotate y="1" angle="30"/><translate x="0.1" y="0.3" z="0.9"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.4, 0.7"/></bsdf>
    </shape>
</scene>
